"""AttCAT explanations of the LTL Transformer: which formula tokens drive a decision.

AttCAT (Qiang et al., NeurIPS 2022) scores token ``i`` at encoder layer ``l`` as

    AttCAT_i^l = mean_heads(α_i^l) · Σ_d (∇h_i^l ⊙ h_i^l)

where ``h^l`` are the token features *output* by block ``l``, ``∇h^l = ∂y/∂h^l`` the gradient of
a target scalar ``y``, and ``α_i^l`` the attention token ``i`` *receives* in block ``l``
(averaged over the heads and over the non-pad query rows). The per-layer scores are signed and
not normalised; their sum over layers is the token's AttCAT score. The target ``y`` used by
``hytl-explain`` is the logit of the primitive the policy chooses (the natural "class" of the
decision); any scalar computed from the encoder's output works. :func:`explain_model` explains
that decision of a trained :class:`hytl_sb3.HybridSAC`.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch as th
from torch import nn

from hytl_sb3.hybrid_sac import HybridSAC
from hytl_sb3.hybrid_sac.env_facts import env_facts
from hytl_sb3.task_representation import WAYPOINT_KEY


def attcat_from_layers(
    hidden: list[th.Tensor], gradients: list[th.Tensor], attentions: list[th.Tensor], pad_mask: th.Tensor
) -> th.Tensor:
    """AttCAT scores from per-layer features, their gradients and attention weights.

    :param hidden: per layer, ``(N, M, D)`` token features output by the block
    :param gradients: per layer, ``(N, M, D)`` gradients of the target with respect to them
    :param attentions: per layer, ``(N, H, M, M)`` attention weights (query × key)
    :param pad_mask: ``(N, M)`` bool, True at pad positions
    :return: ``(L, N, M)`` signed scores, zero at pad positions
    """
    valid_queries = (~pad_mask).to(hidden[0].dtype)  # (N, M)
    scores = []
    for features, gradient, attention in zip(hidden, gradients, attentions, strict=True):
        head_mean = attention.mean(dim=1)  # (N, M_query, M_key)
        received = (head_mean * valid_queries.unsqueeze(-1)).sum(dim=1) / valid_queries.sum(
            dim=1, keepdim=True
        )
        cat = (gradient * features).sum(dim=-1)  # (N, M)
        scores.append(received * cat * valid_queries)
    return th.stack(scores)


def attcat(encoder: nn.Module, target: Callable[[], th.Tensor]) -> tuple[np.ndarray, np.ndarray]:
    """Run ``target()`` (which must call ``encoder``) and return the AttCAT scores of its formula.

    :param encoder: an :class:`~hytl_sb3.task_representation.LTLTransformer` (any module with
        ``blocks`` of pre-LN blocks that record attention, and ``token_features``)
    :param target: computes the scalar ``y`` to explain, calling the encoder exactly once on the
        token rows to explain
    :return: ``(L, N, M)`` scores and the ``(N, M)`` pad mask, as numpy arrays
    """
    blocks = list(encoder.blocks)
    outputs: list[th.Tensor] = []
    pad_masks: list[th.Tensor] = []

    def keep_output(module: nn.Module, args: tuple[th.Tensor, ...], output: th.Tensor) -> None:
        outputs.append(output)
        pad_masks.append(args[1])

    handles = [block.register_forward_hook(keep_output) for block in blocks]
    recorded = [block.record_attention for block in blocks]
    try:
        for block in blocks:
            block.record_attention = True
        with th.enable_grad():
            value = target()
            if value.numel() != 1:
                raise ValueError(f"the AttCAT target must be a scalar, got shape {tuple(value.shape)}")
            if len(outputs) != len(blocks):
                raise ValueError("the target must call the encoder exactly once")
            gradients = th.autograd.grad(value.sum(), outputs, allow_unused=False)
        attentions = [block.last_attention for block in blocks]
    finally:
        for handle in handles:
            handle.remove()
        for block, flag in zip(blocks, recorded, strict=True):
            block.record_attention = flag
    scores = attcat_from_layers([o.detach() for o in outputs], list(gradients), attentions, pad_masks[0])
    return scores.detach().cpu().numpy(), pad_masks[0].cpu().numpy()


def explain_model(model: HybridSAC, observation: dict[str, np.ndarray]) -> tuple[np.ndarray, list[str], str]:
    """AttCAT scores of the primitive a model chooses in one observation (its mode).

    The target is the chosen primitive's logit; with waypoints, the observation gets the
    waypoint a deterministic plan makes current in it.

    :param model: a model with the LTL Transformer (presets ``hytl``, ``traps-tf-ltl``) and an env
    :param observation: one (not vectorised) observation of the model's env
    :return: ``(layers, tokens)`` scores of the formula's non-pad tokens, the token names and
        the chosen primitive's name
    :raises ValueError: for a model without the LTL Transformer
    """
    policy = model.policy
    encoder = getattr(policy.features_extractor, "ltl_encoder", None)
    if encoder is None or not hasattr(encoder, "blocks"):
        raise ValueError("hytl-explain needs a run with the LTL Transformer (presets hytl, traps-tf-ltl)")
    batch = {key: np.asarray(value)[None] for key, value in observation.items()}
    if model.use_waypoints and WAYPOINT_KEY not in batch:
        batch, _ = model.waypoint_observation(batch, deterministic=True)
    tensors, _ = policy.obs_to_tensor(batch)
    policy.set_training_mode(False)
    chosen = int(policy.primitive_logits(tensors).argmax(dim=-1)[0])
    scores, pad_mask = attcat(encoder, lambda: policy.primitive_logits(tensors)[0, chosen])
    keep = ~pad_mask[0]
    facts = env_facts(model.env)
    assert facts.vocabulary is not None
    tokens = [facts.vocabulary.tokens[int(token)] for token in batch["ltl"][0][keep]]
    return scores[:, 0, keep], tokens, facts.primitive_names[chosen]
