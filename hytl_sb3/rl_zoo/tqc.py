"""RL Zoo hyperparameters of sb3-contrib's TQC on the HyTL flat ids: ``--algo tqc --conf-file hytl_sb3.rl_zoo.tqc``.

TQC's own defaults for its critics: 5 critics of 25 quantiles, the top 2 per net dropped.
"""

from hytl_sb3.rl_zoo import OFF_POLICY, for_every_flat_id

hyperparams = for_every_flat_id(
    {
        **OFF_POLICY,
        "top_quantiles_to_drop_per_net": 2,
        "policy_kwargs": {"net_arch": [256, 256], "n_critics": 5},
    }
)
