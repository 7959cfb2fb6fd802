# SAC on BonnieWalk-v1: the off-policy alternative (more sample-efficient, slower per step).
name: walk_sac
algo: sac
total_timesteps: 1000000
seed: 0
env:
  id: BonnieWalk-v1
  n_envs: 1
  vec_env: dummy
algo_kwargs:
  learning_rate: 0.0003
  buffer_size: 300000
  batch_size: 256
  gamma: 0.99
  tau: 0.005
  learning_starts: 5000
  train_freq: 1
  gradient_steps: 1
policy_kwargs:
  net_arch: [128, 128]
normalize_reward: false
checkpoint_every: 50000
eval_every: 50000
eval_episodes: 5
