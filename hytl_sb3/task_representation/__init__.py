"""The task representation module: LTL formula encoders and the observation features extractor.

The progressed formula arrives as a row of token ids in prefix order
(:class:`hytl_envs.ltl.Vocabulary`, pads :data:`hytl_envs.ltl.PAD` at the end). Two encoders
turn a batch of rows into one feature vector per row:

* :class:`LTLTransformer` (:mod:`~hytl_sb3.task_representation.transformer`), HyTL's encoder
  (paper, Sec. "task representation"): token embedding, frequency (sinusoidal) positional
  embedding, ``L`` pre-LayerNorm encoder blocks and a final LayerNorm, with pad positions
  masked in attention and in the mean pooling.
* :class:`LTL2ActionGNN` (:mod:`~hytl_sb3.task_representation.ltl2action`), the relational GCN
  of LTL2Action over the formula's syntax tree.

Within one task a batch holds only a handful of distinct formulas, so :func:`encode_unique_rows`
(:mod:`~hytl_sb3.task_representation.batching`) encodes each distinct row once and gathers the
result back (exact: same outputs, same gradients). :class:`HybridFeaturesExtractor`
(:mod:`~hytl_sb3.task_representation.extractor`) concatenates the robot state, the formula
features and the current waypoint into the features every head of the policy sees; in inference
(``predict``) it keeps each batch's formula encoding while the formulas do not change (exact
too, and dropped whenever the weights may have changed).
"""

from hytl_sb3.task_representation.batching import encode_unique_rows, unique_rows
from hytl_sb3.task_representation.extractor import (
    WAYPOINT_DIM,
    WAYPOINT_KEY,
    WAYPOINT_PROGRESS_KEY,
    HybridFeaturesExtractor,
)
from hytl_sb3.task_representation.ltl2action import (
    LEFT_EDGE,
    RIGHT_EDGE,
    SELF_EDGE,
    UNARY_EDGE,
    LTL2ActionGNN,
    syntax_tree_edges,
)
from hytl_sb3.task_representation.transformer import LTLTransformer, PreLNEncoderBlock, sinusoidal_positions

__all__ = [
    "LEFT_EDGE",
    "RIGHT_EDGE",
    "SELF_EDGE",
    "UNARY_EDGE",
    "WAYPOINT_DIM",
    "WAYPOINT_KEY",
    "WAYPOINT_PROGRESS_KEY",
    "HybridFeaturesExtractor",
    "LTL2ActionGNN",
    "LTLTransformer",
    "PreLNEncoderBlock",
    "encode_unique_rows",
    "sinusoidal_positions",
    "syntax_tree_edges",
    "unique_rows",
]
