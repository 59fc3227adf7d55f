"""Fuzz the live API with schemathesis for a fixed time (every check, stateful through the OpenAPI links).

Starts ``ergosar serve`` (embedded mode, one worker, an API key) on a free loopback port with a fresh data
directory, runs ``st run`` against its ``/api`` document with the settings and hooks of
``tests/service/fuzz/`` (real GeoTIFF uploads and valid inputs half of the time), prints schemathesis'
summary and writes the section ``fuzz`` of docs/benchmarks.md. Exit code: schemathesis'.

Usage: ``python benchmarks/fuzz_service.py --seconds 120`` (``make fuzz-api``).
"""

from __future__ import annotations

import argparse
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx

REPO = Path(__file__).resolve().parents[1]
FUZZ = REPO / "tests" / "service" / "fuzz"
sys.path.insert(0, str(FUZZ))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from hooks import write_geotiff  # noqa: E402
from report import write_section  # noqa: E402

KEY = "fuzz-key"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=int, default=120)
    # one: hypothesis describes strategies with ast.parse, which CPython 3.11.7 cannot run in two threads at once
    parser.add_argument("--workers", default="1", help="schemathesis workers")
    parser.add_argument("--no-report", action="store_true", help="do not write docs/benchmarks.md")
    parser.add_argument("--server-log", type=Path, default=None, help="keep the server's log here")
    args = parser.parse_args(argv)
    tmp = Path(tempfile.mkdtemp(prefix="ergosar-fuzz-"))
    port = free_port()
    env = {k: v for k, v in os.environ.items() if not k.startswith("ERGOSAR_")}
    env.update(
        ERGOSAR_DATA_DIR=str(tmp / "data"), ERGOSAR_WORKERS="1", ERGOSAR_API_KEYS=KEY,
        ERGOSAR_FUZZ_GEOTIFF=str(write_geotiff(tmp / "fuzz.tif")), PYTHONUNBUFFERED="1",
    )  # fmt: skip
    log = (tmp / "server.log").open("wb")
    server = subprocess.Popen(
        [sys.executable, "-m", "ergosar", "serve", "--port", str(port), "--log-level", "warning"],
        env=env, cwd=REPO, stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
    )  # fmt: skip
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                if httpx.get(url + "/health", timeout=2).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            if time.monotonic() > deadline or server.poll() is not None:
                raise RuntimeError("the server did not start")
            time.sleep(0.2)
        st = Path(sys.executable).with_name("st")
        cmd = [
            str(st), "--config-file", str(FUZZ / "schemathesis.toml"), "run", f"{url}/api",
            "-H", f"Authorization: Bearer {KEY}", "--max-time", str(args.seconds), "-w", args.workers,
            "--no-color",
        ]  # fmt: skip
        env_st = {**env, "SCHEMATHESIS_HOOKS": str(FUZZ / "hooks.py")}
        t0 = time.monotonic()
        proc = subprocess.run(cmd, env=env_st, cwd=tmp, capture_output=True, text=True)
        elapsed = time.monotonic() - t0
        out = proc.stdout + proc.stderr
        print(out)
    finally:
        server.terminate()
        try:
            server.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(server.pid, 9)
        log.close()
    summary = out[out.find("SUMMARY") :] if "SUMMARY" in out else out[-3000:]
    summary = "\n".join(line.rstrip() for line in summary.splitlines()[1:] if line.strip())
    verdict = "met" if proc.returncode == 0 else "missed"
    md = "\n".join(
        [
            "## API fuzzing (schemathesis)",
            "",
            f"`st run` for {args.seconds} s ({elapsed:.0f} s wall) against a live `ergosar serve` (embedded, one "
            "worker, an API key), every check, stateful through the OpenAPI links, with the settings and hooks "
            "of `tests/service/fuzz/`. Target: 0 failures of any check: "
            f"**{verdict}** (schemathesis exit code {proc.returncode}).",
            "",
            "```",
            summary,
            "```",
        ]
    )
    if not args.no_report:
        write_section("fuzz", md, command=f"python benchmarks/fuzz_service.py --seconds {args.seconds}")
    log_text = (tmp / "server.log").read_text(errors="replace")
    tracebacks = log_text.count("Traceback")
    print(f"server log: {tracebacks} tracebacks, {log_text.count(' 500 ')} responses 500")
    if args.server_log is not None:
        shutil.copy(tmp / "server.log", args.server_log)
    shutil.rmtree(tmp, ignore_errors=True)
    return proc.returncode or (1 if tracebacks else 0)


if __name__ == "__main__":
    sys.exit(main())
