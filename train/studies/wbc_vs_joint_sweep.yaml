# The small sweep before the study (issue 11): the same effort for both arms, one seed, a third
# of the study's budget. Each arm's better learning rate (fewer falls at the end over the
# selection's 100 episodes, then return) goes into its config for wbc_vs_joint.yaml.
#   python -m train study --config wbc_vs_joint_sweep     # 4 trials x 1 M steps; resumes
# Learning rate is the setting PPO's results depend on most at a fixed batch (Andrychowicz et
# al. 2021, "What matters in on-policy RL"); both arms keep everything else of their configs.
name: wbc_vs_joint_sweep
configs: [walk_v2_ppo_study, joint_ppo]
seeds: [0]
total_timesteps: 1000000
runs_dir: runs/study
grid:
  algo_kwargs.learning_rate: [0.0003, 0.0001]
