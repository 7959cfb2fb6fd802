# PPO on BonnieStand-v1 with pushes: learn to stand and recover (stepping is allowed).
name: stand_ppo
algo: ppo
total_timesteps: 500000
seed: 0
env:
  id: BonnieStand-v1
  n_envs: 2
  vec_env: subproc
  kwargs:
    push_interval_s: [2.0, 4.0]
    push_impulse_ns: 4.0
algo_kwargs:
  n_steps: 1024
  batch_size: 256
  n_epochs: 5
  learning_rate: 0.0003
policy_kwargs:
  net_arch: [128, 128]
  log_std_init: -1.0
checkpoint_every: 50000
eval_every: 50000
eval_episodes: 5
