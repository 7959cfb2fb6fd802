name: walk_ppo
algo: ppo
total_timesteps: 5000000
seed: 0
env:
  id: BonnieWalk-v1
  kwargs: {}
  n_envs: 2
  vec_env: subproc
algo_kwargs:
  n_steps: 1024
  batch_size: 256
  n_epochs: 5
  learning_rate: 0.0003
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
policy_kwargs:
  net_arch:
  - 128
  - 128
  log_std_init: -1.0
normalize_reward: true
checkpoint_every: 50000
eval_every: 100000
eval_episodes: 5
