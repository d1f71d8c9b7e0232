"""A run that SIGKILLs itself at a named point, as a crash, an OOM kill or a preemption would end it; the test
resumes it and compares the result with the uninterrupted run's.

Points: `row:STEP` (just after train.csv's row of STEP, before that step's evaluation and checkpoint), `bridge`
(while the online buffer is built), `commit:STEP` (checkpoint STEP written to Orbax's temporary folder, not yet
renamed into place).

usage: killed_run.py POINT RUN_FLAGS_JSON   (RunConfig.from_flags keywords; relative dirs are from the cwd)"""

import json
import os
import signal
import sys

from orbax.checkpoint._src.path import atomicity

from mjx_o2o.train.config import RunConfig
from mjx_o2o.train.progress import RunReport, is_evaluation
from mjx_o2o.train.run import Run
from mjx_o2o.train.trainer import Trainer


def die(*_):
    os.kill(os.getpid(), signal.SIGKILL)


point, flags = sys.argv[1], json.loads(sys.argv[2])
kind, _, step = point.partition(":")
if kind == "row":
    report = RunReport.__call__

    def report_then_die(self, at, metrics):
        report(self, at, metrics)
        if at == int(step) and not is_evaluation(metrics):
            die()

    RunReport.__call__ = report_then_die
elif kind == "bridge":
    Trainer.seed_online_buffer = die
elif kind == "commit":
    finalize = atomicity.AtomicRenameTemporaryPath.finalize

    async def die_before_the_rename(self):
        if self.get_final().name == step:
            die()
        await finalize(self)

    atomicity.AtomicRenameTemporaryPath.finalize = die_before_the_rename
else:
    raise SystemExit(f"unknown kill point {point!r}")
Run(RunConfig.from_flags(**flags)).run()
raise SystemExit("the run ended without reaching its kill point")
