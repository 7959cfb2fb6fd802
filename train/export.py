"""Export a trained policy to ONNX, with the observation normalisation folded in.

The graph computes ``clip(actor(clip((obs - mean) / sqrt(var + eps), -c, c)), -1, 1)``: the same
deterministic action as SB3's ``predict`` on the ``VecNormalize``-d observation (PPO: the Gaussian's
mean, clipped to the action space; SAC: ``tanh`` of the mean). After writing, the export is checked
against ``predict`` on observations drawn around the normalisation statistics (out to 20 standard
deviations, so the clips are exercised); a difference above 1e-5 raises. ``tests/train`` also
checks it on real observations from the environment.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import torch
from stable_baselines3 import PPO, SAC

from train import atomic
from train.deploy import trained_action_layer
from train.policy import TrainedPolicy, load_policy
from wbc.locomotion.onnx_policy import ACTION_LAYER_KEY

PARITY_TOLERANCE = 1e-5


class _NormalizedActor(torch.nn.Module):
    def __init__(self, policy: TrainedPolicy) -> None:
        super().__init__()
        self.register_buffer("mean", torch.as_tensor(policy.obs_mean, dtype=torch.float32))
        self.register_buffer("inv_std", torch.as_tensor(
            1.0 / np.sqrt(policy.obs_var + policy.epsilon), dtype=torch.float32))
        self.clip_obs = float(policy.clip_obs)
        model = policy.model
        if isinstance(model, PPO):
            p = model.policy
            extractor = getattr(p, "pi_features_extractor", p.features_extractor)
            self.features, self.latent, self.head = extractor, p.mlp_extractor.policy_net, \
                p.action_net
            self.squash = False
        elif isinstance(model, SAC):
            actor = model.actor
            self.features, self.latent, self.head = actor.features_extractor, actor.latent_pi, \
                actor.mu
            self.squash = True
        else:
            raise TypeError(f"cannot export {type(model).__name__}")

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        x = torch.clamp((observation - self.mean) * self.inv_std, -self.clip_obs, self.clip_obs)
        action = self.head(self.latent(self.features(x)))
        if self.squash:
            action = torch.tanh(action)
        return torch.clamp(action, -1.0, 1.0)


def export_onnx(policy_path: str | Path, out: str | Path, check: bool = True,
                trust_pickle: bool = False) -> float:
    """Write ``out`` (atomically); return the largest action difference to SB3's ``predict``
    (checked). ``trust_pickle``: see :func:`train.policy.load_policy`."""
    policy = load_policy(policy_path, trust_pickle=trust_pickle)
    module = _NormalizedActor(policy).eval()
    size = policy.obs_mean.shape[0]
    dummy = torch.zeros(1, size)
    # The TorchScript exporter (dynamo=False): the torch.export-based one needs onnxscript, an
    # extra dependency, to export a two-layer MLP.
    graph = io.BytesIO()
    torch.onnx.export(module, (dummy,), graph, input_names=["observation"],
                      output_names=["action"], dynamic_axes={"observation": {0: "batch"}},
                      opset_version=17, dynamo=False)
    data = graph.getvalue()
    layer = trained_action_layer(Path(policy_path))
    if layer is not None:
        # The robot-side runner reads it and refuses to drive another layer
        # (wbc.deploy.PolicyRunner): the file says what it was trained on.
        import onnx

        proto = onnx.load_from_string(data)
        entry = proto.metadata_props.add()
        entry.key, entry.value = ACTION_LAYER_KEY, layer
        data = proto.SerializeToString()
    atomic.write_bytes(out, data)
    if not check:
        return float("nan")
    from wbc.locomotion.onnx_policy import OnnxPolicy

    onnx_policy = OnnxPolicy(str(out))  # just written, not yet in a manifest
    rng = np.random.default_rng(0)
    samples = [policy.obs_mean + np.sqrt(policy.obs_var) * rng.normal(size=size) * scale
               for scale in (0.0, 0.5, 1.0, 3.0, 20.0) for _ in range(20)]
    worst = 0.0
    for observation in samples:
        observation = observation.astype(np.float32)
        expected, _ = policy.predict(observation)
        actual, _ = onnx_policy.predict(observation)
        worst = max(worst, float(np.max(np.abs(expected - actual))))
    if worst > PARITY_TOLERANCE:
        raise RuntimeError(f"ONNX export differs from predict by {worst:.2e} > "
                           f"{PARITY_TOLERANCE:g}")
    return worst
