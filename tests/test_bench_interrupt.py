"""A `portal bench` stopped mid-run (Ctrl-C at its terminal, or SIGTERM from `kill` or a batch
system's time limit) ends its worker processes and records the interrupted run in runs.jsonl."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest
from child_process import alive, live_children, wait_until

from portal_service.evaluation import store

REPO = Path(__file__).resolve().parents[1]

# Two POMCP cells at 1 s per action: an episode lasts far longer than the test waits for it.
LONG_RUN = ("bench", "--grid", "paper", "--algos", "pomcp", "--skip", "pomcp/0.25s", "--skip", "references",
            "--domains", "office", "--locations", "2", "--variances", "low", "--episodes", "1", "--jobs", "1")


@pytest.mark.parametrize("how", ["sigterm", "ctrl-c"])
def test_interrupted_bench_ends_its_workers_and_records_the_run(tmp_path, how):
    out = tmp_path / "paper"
    # Ctrl-C reaches the whole process group; a shell may have started us with SIGINT ignored,
    # which the child would inherit, so give it the default a terminal's program has.
    bench = subprocess.Popen([sys.executable, "-m", "portal_service.cli", *LONG_RUN, "--out", str(out)],
                             cwd=REPO, env=dict(os.environ, PYTHONPATH=str(REPO)), text=True,
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True,
                             preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    stderr: list[str] = []
    threading.Thread(target=lambda: stderr.extend(bench.stderr), daemon=True).start()
    workers: list[int] = []
    try:
        assert wait_until(lambda: any(line.startswith("bench: grid paper") for line in stderr)
                          or bench.poll() is not None, 120), "no plan line within 120 s"
        assert " 2 to run on 1 processes" in "".join(stderr), stderr
        assert wait_until(lambda: live_children(bench.pid), 60), "no worker process started within 60 s"
        workers = live_children(bench.pid)
        if how == "sigterm":
            bench.send_signal(signal.SIGTERM)
        else:
            os.killpg(bench.pid, signal.SIGINT)
        try:
            rc = bench.wait(timeout=60)
        except subprocess.TimeoutExpired:
            # Say where it is stuck: the bench's faulthandler writes its threads' stacks to stderr.
            bench.send_signal(signal.SIGUSR1)
            wait_until(lambda: "most recent call first" in "".join(stderr), 10)
            pytest.fail(f"bench still running 60 s after {how}; its stderr:\n{''.join(stderr)}")
        text = "".join(stderr)
        assert rc == 130, text
        assert "bench: interrupted after" in text and "the same command resumes" in text, text
        assert "Traceback" not in text, text
        runs = [json.loads(line) for line in (out / store.RUNS).read_text().splitlines()]
        assert runs[-1]["interrupted"] is True and runs[-1]["ran"] == 0 and runs[-1]["to_run"] == 2, runs[-1]
        assert not (out / store.RESULTS).exists() or not (out / store.RESULTS).read_text().strip()
        for pid in workers:
            assert wait_until(lambda: not alive(pid), 20), f"worker {pid} still running after 20 s"
    finally:
        # Whatever failed above, leave no bench or worker behind (a worker outlives a killed run).
        if bench.poll() is None:
            bench.kill()
        for pid in workers:
            if alive(pid):
                os.kill(pid, signal.SIGKILL)
        bench.wait(timeout=10)


def test_the_interrupt_handler_stops_the_bench_and_ends_a_worker_forked_with_it():
    """A worker forked before its initializer ran has the bench's handler: SIGTERM must end it, not
    raise KeyboardInterrupt on its copy of the bench's stack (which left a bench waiting for it)."""
    from portal_service.cli.bench import interrupt_handler

    before = signal.getsignal(signal.SIGTERM)
    signal.signal(signal.SIGTERM, interrupt_handler(os.getpid()))
    try:
        # The child says when it runs: a signal that lands before Python's after-fork step is lost.
        ready_r, ready_w = os.pipe()
        child = os.fork()
        if child == 0:
            try:
                os.write(ready_w, b"1")
                signal.pause()
                os._exit(4)
            except KeyboardInterrupt:
                os._exit(3)  # the bench's interrupt path, in the worker
            finally:
                os._exit(5)  # the child never returns into pytest
        os.close(ready_w)
        assert os.read(ready_r, 1) == b"1"
        os.close(ready_r)
        os.kill(child, signal.SIGTERM)
        _, status = os.waitpid(child, 0)
        assert os.waitstatus_to_exitcode(status) == 128 + signal.SIGTERM
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGTERM)
            signal.pause()
    finally:
        signal.signal(signal.SIGTERM, before)
