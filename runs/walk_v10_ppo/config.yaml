name: walk_v10_ppo
algo: ppo
total_timesteps: 10000000
seed: 0
env:
  id: BonnieWalk-v9
  kwargs: {}
  n_envs: 16
  vec_env: batched
  n_workers: null
algo_kwargs:
  n_steps: 256
  batch_size: 512
  n_epochs: 5
  learning_rate: 0.0003
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
policy_kwargs:
  net_arch:
  - 256
  - 128
  log_std_init: -1.0
normalize_reward: true
checkpoint_every: 50000
eval_every: 200000
eval_episodes: 10
select_last: 5
select_episodes: 100
torch_threads: 1
curriculum:
  start: 0.3
  full_at_steps: 5000000
adaptive_lr:
  target_kl: 0.02
  min_lr: 1.0e-05
  max_lr: 0.001
  factor: 1.5
