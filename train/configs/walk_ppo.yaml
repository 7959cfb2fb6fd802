# PPO on BonnieWalk-v1 with its default randomization: the shipped walking policy's config.
# 16 environments in one worker process per core (vec_env batched), 16 x 128 = 2048 steps per
# update as before (the shipped policy was trained with 2 x 1024): the same samples per update
# at about 1.5x the steps/s here (benchmarks/training_throughput.py).
name: walk_ppo
algo: ppo
total_timesteps: 5000000
seed: 0
env:
  id: BonnieWalk-v1
  n_envs: 16
  vec_env: batched
algo_kwargs:
  n_steps: 128
  batch_size: 256
  n_epochs: 5
  learning_rate: 0.0003
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
policy_kwargs:
  net_arch: [128, 128]
  # A zero action is already the scripted stepping gait: explore around it, not everywhere.
  log_std_init: -1.0
normalize_reward: true
checkpoint_every: 50000
eval_every: 100000
eval_episodes: 5
# One thread: torch's second thread competes with the environment workers for the two cores.
torch_threads: 1
