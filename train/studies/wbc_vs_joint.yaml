# The study of what the WBC layer buys (issue 11): PPO from scratch on the WBC env
# (walk_v2_ppo_study, BonnieWalk-v2) and on its joint-space twin (joint_ppo,
# BonnieJointWalk-v2), 3 seeds each, the same 3 M-step budget and settings.
#   python -m train study --config wbc_vs_joint     # sequential; rerun to resume
#   python scripts/study_figure.py --study runs/study/wbc_vs_joint
# Trials go to runs/study/wbc_vs_joint/<config>_seed=<seed>, each an ordinary run folder.
name: wbc_vs_joint
configs: [walk_v2_ppo_study, joint_ppo]
seeds: [0, 1, 2]
total_timesteps: 3000000
runs_dir: runs/study
# The small sweep for each (the same effort for both): add e.g.
#   grid:
#     algo_kwargs.learning_rate: [0.0003, 0.0001]
# and every config x value x seed is a trial.
