"""Validation off the event loop: worker processes check lists against the wire contract.

``VehicleList.model_validate_json`` is most of the gateway's CPU per list (~0.2 ms for 30
objects with predictions on the 2-core box), and it holds the GIL, so one process tops out at
one core. With ``validation_workers >= 1`` request bodies are validated in separate processes
while the event loop keeps doing I/O, dedup, the spool and the zenoh puts. Workers return only
what the gateway needs (site, seq, capture time); the bytes that are spooled and published are
the validated input lines themselves.

Each worker is a child process on a pair of pipes, driven from the event loop with no threads:
one length-prefixed frame per body out, one small pickled answer back, in order. (A
ProcessPoolExecutor spent more of the gateway's GIL on its feeder and manager threads, and their
pickling of every body, than the validation it moved away.) A worker reads until its stdin
closes, so it ends with the gateway, however the gateway ends. A worker that dies fails the
bodies it held with 503 (the edge resends them: ingest is idempotent) and is started again.
"""

from __future__ import annotations

import asyncio
import collections
import fcntl
import logging
import pickle
import signal
import struct
import sys
from pathlib import Path
from typing import NamedTuple

from msight_cloud_gateway.parsing import BadInput, parse_json_batch, parse_one, split_ndjson

log = logging.getLogger(__name__)

KINDS = ("ndjson", "json", "one")
_REQUEST = struct.Struct(">IBI")  # body length, kind index, max_lists
_REPLY = struct.Struct(">I")  # answer length
_READY = b"R"
PIPE_BYTES = 1 << 20


class ListMeta(NamedTuple):
    """The fields of a validated VehicleList that the gateway acts on."""

    site_id: str
    seq: int
    capture_time_ns: int


Item = tuple[ListMeta, bytes]
Answer = tuple  # ("ok", [(site, seq, capture_ns, payload | None)]) or ("bad", status, reason, message)


def validate_body(kind: str, body: bytes, max_lists: int) -> Answer:
    """Validate a body (``kind``: ndjson, json or one); runs in a worker, answers in plain tuples.

    A line forwarded as received comes back as None (no bytes sent back); only a list that had
    to be re-serialised (JSON batches, multi-line messages) carries its new bytes.
    """
    try:
        if kind == "json":
            return (
                "ok",
                [(vl.site_id, vl.seq, vl.capture_time_ns, p) for vl, p in parse_json_batch(body, max_lists=max_lists)],
            )
        lines = split_ndjson(body, max_lists=max_lists) if kind == "ndjson" else [body.strip()]
        out = []
        for i, line in enumerate(lines):
            vl, payload = parse_one(line, f"line {i + 1}" if kind == "ndjson" else "")
            out.append((vl.site_id, vl.seq, vl.capture_time_ns, None if payload == line else payload))
        return ("ok", out)
    except BadInput as exc:
        return ("bad", exc.status_code, exc.reason, exc.message)


def _widen_pipe(fd: int, size: int = PIPE_BYTES) -> None:
    """Let a whole batch sit in the pipe: with the default 64 KiB a 60 KB body already fills it, and
    the worker then waits for the busy event loop to push each remaining piece (measured: ~190 ms
    queueing at 1,400 lists/s with both processes half idle)."""
    try:
        fcntl.fcntl(fd, fcntl.F_SETPIPE_SZ, min(size, int(Path("/proc/sys/fs/pipe-max-size").read_text())))
    except (OSError, ValueError, AttributeError):  # not a pipe, not Linux: the default size works, slower
        pass


def serve(stdin=None, stdout=None) -> None:  # noqa: ANN001 - binary streams
    """The worker's loop: a request frame in, an answer frame out, until stdin closes."""
    # A terminal's Ctrl-C and a supervisor's SIGTERM to the whole process group (``msight up``)
    # are for the gateway: it stops us by closing our stdin once it has drained, and we end on EOF.
    # Dying on them instead made the gateway log errors and start new workers while it stopped.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    stdin = stdin or sys.stdin.buffer
    stdout = stdout or sys.stdout.buffer
    _widen_pipe(stdin.fileno())
    stdout.write(_READY)
    stdout.flush()
    while len(header := stdin.read(_REQUEST.size)) == _REQUEST.size:
        size, kind, max_lists = _REQUEST.unpack(header)
        body = stdin.read(size)
        if len(body) != size:
            break
        try:
            answer = validate_body(KINDS[kind], body, max_lists)
        except Exception as exc:  # noqa: BLE001 - a bug must not kill the worker; the request gets 500
            answer = ("bad", 500, "validator_error", f"validation failed: {type(exc).__name__}")
        reply = pickle.dumps(answer, protocol=pickle.HIGHEST_PROTOCOL)
        stdout.write(_REPLY.pack(len(reply)) + reply)
        stdout.flush()


class _Worker:
    """One validation process; answers come back in the order the bodies were sent."""

    def __init__(self, proc: asyncio.subprocess.Process) -> None:
        self.proc = proc
        self.waiting: collections.deque[asyncio.Future[Answer]] = collections.deque()
        self.reader: asyncio.Task[None] | None = None
        self.dead = False  # set by the reader when the worker's stdout ends

    async def read_answers(self) -> None:
        out = self.proc.stdout
        assert out is not None
        try:
            while True:
                (size,) = _REPLY.unpack(await out.readexactly(_REPLY.size))
                answer = pickle.loads(await out.readexactly(size))
                future = self.waiting.popleft()
                if not future.done():
                    future.set_result(answer)
        except (asyncio.IncompleteReadError, ConnectionError):
            pass
        finally:
            self.dead = True
            while self.waiting:
                future = self.waiting.popleft()
                if not future.done():
                    future.set_result(("bad", 503, "validator_down", "validation worker stopped; resend"))


class Validator:
    """Validates request bodies inline (``workers == 0``) or in worker processes."""

    def __init__(self, workers: int) -> None:
        self.workers = workers
        self._procs: list[_Worker] = []
        self._closing = False
        self._respawns: set[asyncio.Future[None]] = set()

    async def _spawn(self) -> _Worker:
        proc = await asyncio.create_subprocess_exec(
            sys.executable, "-m", "msight_cloud_gateway.validation",
            stdin=asyncio.subprocess.PIPE, stdout=asyncio.subprocess.PIPE,
        )  # fmt: skip
        assert proc.stdout is not None
        try:  # the ready byte: the worker has imported the contracts
            ready = await proc.stdout.readexactly(len(_READY))
        except asyncio.IncompleteReadError:
            ready = b""
        if ready != _READY:
            proc.kill()
            await proc.wait()
            raise RuntimeError("a validation worker did not start (its error is on stderr above)")
        worker = _Worker(proc)
        worker.reader = asyncio.create_task(worker.read_answers())
        worker.reader.add_done_callback(lambda _: self._ended(worker))
        return worker

    def _ended(self, worker: _Worker) -> None:
        if not self._closing:
            self._respawns.add(task := asyncio.ensure_future(self._replace(worker)))
            task.add_done_callback(self._respawns.discard)

    async def start(self) -> None:
        self._procs = list(await asyncio.gather(*(self._spawn() for _ in range(self.workers))))

    def pids(self) -> list[int]:
        return [w.proc.pid for w in self._procs]

    async def _replace(self, worker: _Worker) -> None:
        if worker.proc.returncode is None:  # its stdout closed: it is exiting, or broken
            worker.proc.kill()
        code = await worker.proc.wait()
        if self._closing:
            return
        log.error("validation worker %d exited with %s; starting another", worker.proc.pid, code)
        try:
            fresh = await self._spawn()
        except Exception as exc:  # noqa: BLE001 - keep validating on the others / inline
            log.error("could not start a validation worker: %s", exc)
            self._procs = [w for w in self._procs if w is not worker]
            return
        if self._closing:  # aclose began while it started and did not see it: stop it here
            await self._stop(fresh, 2.0)
            return
        self._procs = [fresh if w is worker else w for w in self._procs]

    async def validate(self, kind: str, body: bytes, *, max_lists: int) -> list[Item]:
        """Validated items of a body (``kind``: ndjson, json or one); raises BadInput."""
        live = [w for w in self._procs if not w.dead]
        if not live:  # none configured, or all being restarted
            answer = validate_body(kind, body, max_lists)
        else:
            worker = min(live, key=lambda w: len(w.waiting))
            future: asyncio.Future[Answer] = asyncio.get_running_loop().create_future()
            worker.waiting.append(future)
            stdin = worker.proc.stdin
            assert stdin is not None
            try:
                stdin.write(_REQUEST.pack(len(body), KINDS.index(kind), max_lists))
                stdin.write(body)
                await stdin.drain()
            except (ConnectionError, RuntimeError):
                pass  # the worker is gone: its reader fails what it held, this one included
            answer = await future
        if answer[0] == "bad":
            _, status, reason, message = answer
            raise BadInput(status, reason, message)
        items = answer[1]
        lines: list[bytes] = []
        if any(p is None for *_, p in items):
            lines = split_ndjson(body, max_lists=max_lists) if kind == "ndjson" else [body.strip()]
        out: list[Item] = []
        for i, (site, seq, capture_ns, payload) in enumerate(items):
            out.append((ListMeta(site, seq, capture_ns), payload if payload is not None else lines[i]))
        return out

    async def aclose(self, timeout_s: float = 2.0) -> None:
        """Close the workers' stdin (they finish what they hold and exit); kill any that linger."""
        self._closing = True
        procs, self._procs = self._procs, []
        await asyncio.gather(*(self._stop(w, timeout_s) for w in procs))
        # A replacement still starting stops itself (_replace); wait for it, so none outlives us.
        await asyncio.gather(*self._respawns, return_exceptions=True)

    @staticmethod
    async def _stop(w: _Worker, timeout_s: float) -> None:
        if w.proc.stdin is not None and not w.proc.stdin.is_closing():
            w.proc.stdin.close()
        try:
            await asyncio.wait_for(w.proc.wait(), timeout_s)
        except TimeoutError:
            w.proc.kill()
            await w.proc.wait()
        if w.reader is not None:
            await w.reader


if __name__ == "__main__":
    serve()
