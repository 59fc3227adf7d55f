"""``sleep``: an internal test process of the job machinery (listed only with ERGOSAR_ENABLE_TEST_PROCESSES)."""

from __future__ import annotations

import time
from typing import Any

from service.processes.base import Process, ProcessContext
from service.processes.inputs import SleepInputs


def work(ctx: ProcessContext, inputs: SleepInputs) -> dict[str, Any]:
    """Sleep for ``inputs.seconds``, reporting progress (or not looking at the cancel flag at all)."""
    t0 = time.monotonic()
    while True:
        elapsed = time.monotonic() - t0
        if elapsed >= inputs.seconds:
            break
        if not inputs.ignore_cancel:
            ctx.progress(elapsed / max(inputs.seconds, 1e-9), "sleeping")
        time.sleep(0.05)
    if inputs.fail:
        raise ValueError("the sleep process was asked to fail")
    return {"slept_s": inputs.seconds, "attempts": ctx.attempts, "_message": "slept"}


SLEEP: Process[SleepInputs] = Process(
    id="sleep",
    title="Sleep (test process)",
    description="Sleeps, reporting progress; for testing the job machinery.",
    inputs_model=SleepInputs,
    outputs={"slept_s": {"title": "Seconds slept", "description": "", "schema": {"type": "number"}}},
    work=work,
)
