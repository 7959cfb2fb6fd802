# walk_v2_ppo for the study of what the WBC layer buys (train/studies/wbc_vs_joint.yaml): the same
# settings at the study's budget and evaluation interval, so that its curves and joint_ppo's
# are sampled alike.
name: walk_v2_ppo_study
algo: ppo
total_timesteps: 3000000
seed: 0
env:
  id: BonnieWalk-v2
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
eval_every: 100000
eval_episodes: 10
curriculum:
  start: 0.3
  full_at_steps: 2000000  # full size a million steps before the 3 M budget ends
torch_threads: 1
