"""A tiny 4-run sweep (2 alphas × 2 seeds) as one program; saves the final parameters. Run in a subprocess so
the test can choose the number of (forced host) devices before JAX starts."""

import sys

import jax
import numpy as np

import configs
from mjx_o2o.checkpoint import Checkpointer
from mjx_o2o.train.run import Run

out_dir, result_path = sys.argv[1], sys.argv[2]
config = configs.run_config(preset="test", env_name="pointmass", agent="fql", seeds=(0, 1), offline_steps=500,
                            online_steps=500, num_envs=2, eval_interval=500, save_interval=500,
                            exp_dir=f"{out_dir}/exp", checkpoint_dir=f"{out_dir}/ckpt", progress=False)
run = Run(config, sweep={"alpha": [1.0, 10.0]})
outputs = run.run()
state = Checkpointer(run.checkpoint_dir).restore(run.trainer.init_states(run.run_seeds, run.hparams))[0]
leaves = {str(i): np.asarray(x) for i, x in enumerate(jax.tree.leaves(state.agent.params))}
np.savez(result_path, devices=len(jax.devices()), sharded=outputs.timing["devices"],
         success=[float(r["eval/success_rate"]) for r in outputs.final_eval], labels=run.labels, **leaves)
