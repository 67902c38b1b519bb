"""RL Zoo hyperparameters of SB3's SAC on the HyTL flat ids: ``--algo sac --conf-file hytl_sb3.rl_zoo.sac``."""

from hytl_sb3.rl_zoo import OFF_POLICY, for_every_flat_id

hyperparams = for_every_flat_id(OFF_POLICY)
