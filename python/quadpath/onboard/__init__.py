"""The onboard side from Python: quadpath's LCM message types (``msgs``), the recorder (``record``,
``quadpath-record``), the flight runner (``fly``, ``quadpath-fly``), the private network namespace
(``netns``) and finding the installed executables (``apps``).

Layering: imports the core, ``quadpath.paths``, ``quadpath.io``, ``quadpath.analysis`` (fly computes its
flight metrics with the analyzer's code) and ``quadpath.errors``. ``quadpath.io`` may import ``msgs`` (the
message definitions) to write quadpath's own types; nothing else below imports this package.
"""
