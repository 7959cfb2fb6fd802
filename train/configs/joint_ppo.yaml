# PPO on BonnieJointWalk-v2 from scratch: the joint-space twin of walk_v2_ppo (the same task:
# estimated state, commands forward -0.5..1.2 m/s, lateral +-0.4 m/s, yaw +-1.2 rad/s, pushes up
# to 10 N s, friction 0.4..1.2, flat/rough/slope/steps ground), with ten joint position targets
# tracked by a joint PD as the action (bonnie_env.joint_env). Everything but the action layer
# and the exploration noise is walk_v2_ppo's, so that the study compares action layers.
name: joint_ppo
algo: ppo
total_timesteps: 3000000
seed: 0
# 16 environments in one worker process per core (vec_env batched): 16 x 256 = 4096 steps per
# update (legged_gym: 4096 envs x 24 steps on a GPU; on 2 cores the batch is this).
env:
  id: BonnieJointWalk-v2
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
  # legged_gym starts joint policies at std 1.0 (log 0) with action_scale 0.25-0.5; here the
  # action is clipped to [-1, 1] (0.5 rad), so std 0.37 (log -1) already explores +-0.2 rad,
  # the same log std as walk_v2_ppo.
  log_std_init: -1.0
normalize_reward: true
checkpoint_every: 50000
eval_every: 100000
eval_episodes: 10
# Pushes and terrain from 30 % of their size to full size over the first 3 M steps.
curriculum:
  start: 0.3
  full_at_steps: 2000000  # full size a million steps before the 3 M budget ends
# One thread: torch's second thread competes with the environment workers for the two cores.
torch_threads: 1
