"""A local process that tries to run code on a Dask cluster it was not given the credentials of (the attack of issue
21: another local process reaching `quadpath-analyze --dask local:N`). Run as a script by test_dask_security.py:

    python dask_intruder.py MARKER ADDRESS [ADDRESS ...]

For each address (a scheduler, a worker or a nanny) it tries every way in that needs no credentials of the cluster:
as given, as plain tcp:// instead of tls://, and over TLS with credentials of its own (Security.temporary()). Each
way tries to run a function that creates the file MARKER: through a Client (run_on_scheduler) at a scheduler, through
the "run" handler (what Client.run sends) at a worker or a nanny. Prints one JSON list of
{"address", "way", "outcome", "seconds"} where outcome is "ran" or "refused: <the error>"; exit 0 either way.
"""
import asyncio
import json
import sys
import time

#: Seconds an attempt may take to connect (a refused TLS handshake otherwise retries for Dask's 30 s).
CONNECT_TIMEOUT = 5.0


def plant(marker: str) -> str:
    """The code an intruder would run: here it only creates a file."""
    with open(marker, "a"):
        pass
    return "ran"


async def _through_client(address: str, security, marker: str) -> str:
    from distributed import Client

    async with Client(address, security=security, asynchronous=True, timeout=CONNECT_TIMEOUT) as c:
        return await c.run_on_scheduler(plant, marker)


async def _through_run_handler(address: str, security, marker: str) -> str:
    from distributed.core import rpc
    from distributed.protocol.pickle import dumps

    args = security.get_connection_args("client") if security is not None else {}
    r = rpc(address, connection_args=args, timeout=CONNECT_TIMEOUT)
    try:
        reply = await r.run(function=dumps(plant), args=dumps((marker,)), kwargs=dumps({}))
    finally:
        await r.close_rpc()
    return "ran" if reply.get("status") == "OK" else f"refused: {reply}"


async def _attempt(address: str, way: str, marker: str, scheduler: bool) -> dict:
    from distributed import Security

    security = None
    target = address
    if way == "plain tcp":
        target = "tcp://" + address.split("://", 1)[1]
    elif way == "own tls credentials":
        target = "tls://" + address.split("://", 1)[1]
        security = Security.temporary()
    start = time.monotonic()
    try:
        call = _through_client if scheduler else _through_run_handler
        outcome = await asyncio.wait_for(call(target, security, marker), 4 * CONNECT_TIMEOUT)
    except BaseException as e:  # noqa: BLE001 (every failure is the outcome reported)
        outcome = f"refused: {type(e).__name__}: {str(e)[:200]}"
    return {"address": address, "way": way, "outcome": outcome, "seconds": round(time.monotonic() - start, 2)}


async def _main(marker: str, addresses: list[str]) -> list[dict]:
    attempts = []
    for i, address in enumerate(addresses):
        for way in ("as given", "plain tcp", "own tls credentials"):
            attempts.append(_attempt(address, way, marker, scheduler=(i == 0)))
    return list(await asyncio.gather(*attempts))


if __name__ == "__main__":
    results = asyncio.run(_main(sys.argv[1], sys.argv[2:]))
    print(json.dumps(results))
