# A few hundred steps: exercises the whole pipeline (tests/train uses it).
name: smoke_ppo
algo: ppo
total_timesteps: 256
seed: 0
env:
  id: BonnieStand-v1
  n_envs: 1
  vec_env: dummy
  kwargs:
    max_episode_steps: 50
algo_kwargs:
  n_steps: 64
  batch_size: 32
  n_epochs: 1
policy_kwargs:
  net_arch: [32, 32]
  log_std_init: -1.0
checkpoint_every: 128
eval_every: 128
eval_episodes: 1
# The end-of-training selection of best/ on a couple of episodes (tests/train use it).
select_last: 2
select_episodes: 2
