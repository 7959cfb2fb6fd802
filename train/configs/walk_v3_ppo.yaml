# PPO on BonnieWalk-v3 from scratch: v2's task (estimated state with sensor noise and latency,
# commands forward -0.5..1.2 m/s, lateral +-0.4 m/s, yaw +-1.2 rad/s, pushes up to 10 N s,
# friction 0.4..1.2, flat/rough/slope/steps ground) through the v3 action layer
# (wbc.locomotion.layers: the action ranges the v2 policy pressed against widened, the swing
# foot held at the heading, the nominal gait, other gains and WBC v2's). The retrain the
# previous (v3) policy came from (models/policies/walk_v3); every setting but the env id is walk_v2_ppo's, so the two runs
# compare action layers.
name: walk_v3_ppo
algo: ppo
total_timesteps: 10000000
seed: 0
# 16 environments in one worker process per core (vec_env batched): 16 x 256 = 4096 steps per
# update.
env:
  id: BonnieWalk-v3
  n_envs: 16
  vec_env: batched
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
  net_arch: [256, 128]
  # A zero action is already the scripted stepping gait: explore around it, not everywhere.
  log_std_init: -1.0
normalize_reward: true
checkpoint_every: 50000
eval_every: 200000
eval_episodes: 10
# Pushes and terrain from 30 % of their size to full size over the first 5 M steps. A first run
# that reached full size at 3 M fell back from 788 to 332 (full-difficulty evaluation return)
# when it got there, and took 1 M steps to recover half of it.
curriculum:
  start: 0.3
  full_at_steps: 5000000
# One thread: torch's second thread competes with the environment workers for the two cores.
torch_threads: 1
