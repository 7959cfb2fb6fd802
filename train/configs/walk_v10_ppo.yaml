# PPO on BonnieWalk-v9 from scratch: walk_v8_ppo's run on the v9 task, which differs from v6
# (and v8) only in the walking task's terrain mixture: flat 0.2, rough 0.2, slope 0.2, steps
# 0.4. v8 (flat 0.4, rough 0.1, slope 0.1, steps 0.4) fell on steps in 2 of 100 (v6: 6) and
# under 8 N s pushes in 16 (v6: 3); the v9 branch (v6's first 5 M steps, then v8's mixture) kept
# v6's push recovery and not v8's steps (README, "The v8 retrain", "The v9 branch"). This run
# keeps v8's steps and v6's rough ground and slopes, where pushes are met on uneven ground, and
# takes the steps' share from flat ground. Every setting below is walk_v8_ppo's but the id.
#
# PPO on BonnieWalk-v8 from scratch: walk_v6_ppo's run (the shipped policy's) on the v8 task,
# which differs from v6 only in the walking task's terrain mixture: flat 0.4, rough 0.1, slope
# 0.1, steps 0.4 (from 0.4/0.2/0.2/0.2), twice the episodes on the terrain the v6 policy fell
# on (README, "The v6 retrain" and "The v7 retrain"). Everything below is walk_v6_ppo's, whose
# description follows.
#
# PPO on BonnieWalk-v6 from scratch: walk_v4_ppo's run on the v6 task, which differs from v4
# only in the reward's yaw-rate tracking weight (0.75 from 0.5; v5's 1.0 met the yaw-rate
# target with margin, and its chosen and final checkpoints survived 8 N s pushes less, 86-89 %
# against v4's 91-95 %). Everything below is walk_v4_ppo's, whose description follows.
#
# PPO on BonnieWalk-v4 from scratch: the v3 task (estimated state with sensor noise and latency,
# commands forward -0.5..1.2 m/s, lateral +-0.4 m/s, yaw +-1.2 rad/s, friction 0.4..1.2,
# flat/rough/slope/steps ground) with pushes up to 12 N s, through the v4 action layer (v3's
# with the WBC's yaw damping K_wd,z 80). Every PPO setting is walk_v3_ppo's but the learning
# rate, which follows the updates' KL divergence (train.adaptive_lr): v3's constant 3e-4 let
# the mean KL per update grow from 0.026 to 0.19 as the policy's action noise shrank, and its
# evaluations slipped over the last 1.5 M steps.
name: walk_v10_ppo
algo: ppo
total_timesteps: 10000000
seed: 0
# 16 environments in one worker process per core (vec_env batched): 16 x 256 = 4096 steps per
# update.
env:
  id: BonnieWalk-v9
  n_envs: 16
  vec_env: batched
algo_kwargs:
  n_steps: 256
  batch_size: 512
  n_epochs: 5
  # The starting rate; adaptive_lr moves it.
  learning_rate: 0.0003
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
policy_kwargs:
  net_arch: [256, 128]
  # A zero action is already the scripted stepping gait: explore around it, not everywhere.
  log_std_init: -1.0
normalize_reward: true
checkpoint_every: 50000
eval_every: 200000
eval_episodes: 10
# Pushes and terrain from 30 % of their size to full size over the first 5 M steps (v3's).
curriculum:
  start: 0.3
  full_at_steps: 5000000
# Band 0.01..0.04 around 0.02: v3's first million steps ran at 0.026 (the rate stays 3e-4
# there); later updates that move the policy further lower it, by 1.5 per update.
adaptive_lr:
  target_kl: 0.02
  min_lr: 0.00001
  max_lr: 0.001
# One thread: torch's second thread competes with the environment workers for the two cores.
torch_threads: 1
