"""The onboard side from Python: quadpath's LCM message types (``msgs``), the recorder (``record``,
``quadpath-record``), the flight runner (``fly``, ``quadpath-fly``), the private network namespace
(``netns``) and finding the installed executables (``apps``).

Layering (tests/python/test_layers.py): imports the core, ``quadpath.paths``, ``quadpath.io``,
``quadpath.analysis`` (fly computes its flight metrics with the analyzer's code), ``quadpath.sim`` and
``quadpath.errors``; ``record``, ``fly`` and ``apps`` are console-script modules on top. Nothing below imports this
package: ``quadpath.io`` writes quadpath's own types from ``quadpath_msgs`` itself (``quadpath.io.lcm_messages``).
"""
