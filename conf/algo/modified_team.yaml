# @package _global_
# The paper's modified MADDPG with the team reward sum_f r_f for its global critics instead of the
# interference reward ([D12]: which learns better is measured, E3). The same loss as `modified`.
defaults:
  - /ddpg_schema@algo
  - _self_
algo:
  name: modified_team
  critic: decentralized
  twin_global_critic: true
  policy_delay: 2
scenario:
  global_reward: team
