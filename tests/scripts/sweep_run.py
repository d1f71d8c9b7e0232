"""Tiny programs on the test preset, each saving its final parameters and what it sharded to <results>/<case>.npz:
`sweep`, 2 alphas × 2 seeds (4 runs) with an offline and an online phase; `single`, 1 run of 4 envs online only.
Run in a subprocess so the test can choose the number of (forced host) devices, and processes, before JAX starts.

usage: sweep_run.py OUT_DIR RESULTS_DIR CASE[,CASE] [COORDINATOR NUM_PROCESSES PROCESS_ID]"""

import sys
from pathlib import Path

import jax
import numpy as np

from mjx_o2o import distributed

out_dir, results_dir, cases = sys.argv[1], Path(sys.argv[2]), sys.argv[3].split(",")
if len(sys.argv) > 4:
    distributed.initialize(sys.argv[4], int(sys.argv[5]), int(sys.argv[6]))

from mjx_o2o.checkpoint import Checkpointer  # noqa: E402  (after jax.distributed joined: nothing may compute before it)
from mjx_o2o.train.config import RunConfig  # noqa: E402
from mjx_o2o.train.run import Run  # noqa: E402

CASES = {"sweep": (dict(seeds=(0, 1), offline_steps=500, num_envs=2), {"alpha": [1.0, 10.0]}),
         "single": (dict(seeds=(0,), offline_steps=0, num_envs=4), None)}

for case in cases:
    settings, sweep = CASES[case]
    config = RunConfig.from_flags(preset="test", env_name="pointmass", agent="fql", online_steps=500, eval_interval=500,
                                  save_interval=500, exp_dir=f"{out_dir}/exp", checkpoint_dir=f"{out_dir}/ckpt",
                                  run_group=case, progress=False, **settings)
    run = Run(config, sweep=sweep)
    outputs = run.run()
    like = run.trainer.shard(run.trainer.init_states(run.run_seeds, run.hparams))
    params = distributed.to_host(Checkpointer(run.checkpoint_dir).restore(like)[0].agent.params)
    if distributed.is_main():
        results_dir.mkdir(parents=True, exist_ok=True)
        np.savez(results_dir / f"{case}.npz", devices=jax.device_count(), sharded=outputs.timing["devices"],
                 axis=str(outputs.timing["sharded_axis"]), labels=run.labels,
                 success=[float(r["eval/success_rate"]) for r in outputs.final_eval],
                 **{str(i): x for i, x in enumerate(jax.tree.leaves(params))})
