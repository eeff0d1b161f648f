"""HZD policy network: 12 observations -> 45 HZD controller parameters (Castillo et al. 2020).

Architecture (defaults): ``12 -> 32 -> 32 -> 32 -> 32 -> 45``, ReLU hidden activations and a
sigmoid output layer, i.e. ``12*32+32 + 3*(32*32+32) + 32*45+45 = 5069`` parameters. The sigmoid
output ``y in (0, 1)`` is mapped affinely onto per-output physical bounds by an
:class:`OutputScaling` (``lower + y * (upper - lower)``) and split by :func:`decode_outputs`.

Observation layout (12 inputs, ``NUM_OBS``), normalised by :class:`ObservationNormalizer` as
``(obs - offset) / scale`` (then optionally clipped to ``[-clip, clip]``):

=====  ===============  =======  =============  ==============================================
index  name             units    default scale  meaning
=====  ===============  =======  =============  ==============================================
0      ``vx_desired``   m/s      1.0            commanded forward velocity
1      ``vy_desired``   m/s      0.3            commanded lateral velocity
2      ``vx_avg``       m/s      1.0            step-averaged forward pelvis velocity
3      ``vy_avg``       m/s      0.3            step-averaged lateral pelvis velocity
4      ``vx_err_avg``   m/s      1.0            step-averaged forward velocity error
5      ``vy_err_avg``   m/s      0.3            step-averaged lateral velocity error
6      ``roll``         rad      0.2            pelvis roll
7      ``pitch``        rad      0.2            pelvis pitch
8      ``yaw``          rad      1.0            pelvis yaw
9      ``roll_rate``    rad/s    1.0            pelvis roll rate
10     ``pitch_rate``   rad/s    1.0            pelvis pitch rate
11     ``yaw_rate``     rad/s    1.0            pelvis yaw rate
=====  ===============  =======  =============  ==============================================

Output layout (``num_outputs(M) = 10 * (M + 1) + 5``; 45 for the default Bézier degree M = 3):

=================================  =========  ==================================================
indices (M = 3)                    units      meaning
=================================  =========  ==================================================
``0 .. 10(M+1)-1`` (0..39)         rad        Bézier coefficients ``alpha[j, k]`` at index
                                              ``j * (M + 1) + k``, joint ``j`` (rows below),
                                              coefficient ``k = 0..M``
``10(M+1)`` (40)                   --         PD derivative-gain scale ``kd_scale``
``10(M+1)+1 .. +2`` (41, 42)       --         foot-placement gains ``kfp`` (sagittal, lateral)
``10(M+1)+3 .. +4`` (43, 44)       --         torso-regulation gains ``kt`` (pitch, roll)
=================================  =========  ==================================================

Joint rows ``j`` of ``alpha`` (one step, "left leg" sign convention, see
``constants.MIRROR_SIGN`` for mapping onto the right leg): 0-4 stance leg hip roll, hip yaw,
hip pitch, knee, foot; 5-9 swing leg hip roll, hip yaw, hip pitch, knee, foot. Both legs are
bounded by ``constants.LEFT_MOTOR_RANGE_RAD``.

Initialisation: hidden layers use He-normal kernels (truncated normal, variance ``2 / fan_in``)
and zero biases; the output layer uses a truncated normal with standard deviation
``output_kernel_scale / sqrt(fan_in)`` (default 0.01) and zero bias, so the initial
pre-activations are ~0 and the initial outputs sit near ``sigmoid(0) = 0.5``, i.e. at the midpoint
of every output range (the nominal gait, unless the range was clipped by a joint limit).
"""

from collections.abc import Callable, Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
from flax import struct
from jax.flatten_util import ravel_pytree

from hzd_mjx.cassie import constants

__all__ = [
    "NUM_OBS",
    "NUM_HZD_JOINTS",
    "OBS_NAMES",
    "DEFAULT_OBS_SCALE",
    "HZDPolicyNetwork",
    "ObservationNormalizer",
    "OutputScaling",
    "PolicyOutput",
    "bezier_degree_from_num_outputs",
    "count_params",
    "decode_outputs",
    "default_observation_normalizer",
    "default_output_scaling",
    "encode_outputs",
    "flatten_params",
    "init_params",
    "make_policy_fn",
    "normalize_observation",
    "num_outputs",
    "scale_outputs",
    "unflatten_params",
]

#: Number of policy inputs.
NUM_OBS = 12
#: Joints with a Bézier trajectory per step: 5 stance-leg then 5 swing-leg motors.
NUM_HZD_JOINTS = 2 * constants.NUM_LEG_MOTORS
#: Names of the 12 policy inputs, in order.
OBS_NAMES = (
    "vx_desired",
    "vy_desired",
    "vx_avg",
    "vy_avg",
    "vx_err_avg",
    "vy_err_avg",
    "roll",
    "pitch",
    "yaw",
    "roll_rate",
    "pitch_rate",
    "yaw_rate",
)
#: Default normalisation scales of the 12 inputs (m/s, m/s, ..., rad, rad/s), see module doc.
DEFAULT_OBS_SCALE = np.array([1.0, 0.3, 1.0, 0.3, 1.0, 0.3, 0.2, 0.2, 1.0, 1.0, 1.0, 1.0])
#: Number of non-Bézier outputs: kd_scale (1), kfp (2), kt (2).
_NUM_GAIN_OUTPUTS = 5


def num_outputs(bezier_degree: int = 3) -> int:
    """Number of network outputs for Bézier degree ``M``: ``10 * (M + 1) + 5`` (45 for M = 3)."""
    if int(bezier_degree) < 1:
        raise ValueError(f"bezier_degree must be >= 1, got {bezier_degree}")
    return NUM_HZD_JOINTS * (int(bezier_degree) + 1) + _NUM_GAIN_OUTPUTS


def bezier_degree_from_num_outputs(n: int) -> int:
    """Inverse of :func:`num_outputs`; raises ``ValueError`` if ``n`` is not a valid size."""
    m, rem = divmod(int(n) - _NUM_GAIN_OUTPUTS, NUM_HZD_JOINTS)
    if rem != 0 or m < 2:
        raise ValueError(f"{n} is not 10 * (M + 1) + 5 for any degree M >= 1")
    return m - 1


# --------------------------------------------------------------------------------------------
# Network
# --------------------------------------------------------------------------------------------


class HZDPolicyNetwork(nn.Module):
    """MLP ``[..., 12] -> [..., num_outputs]`` with ReLU hidden layers and sigmoid outputs.

    Attributes:
      hidden_sizes: widths of the hidden layers (default four layers of 32).
      num_outputs: output size (default ``num_outputs(3) = 45``).
      output_kernel_scale: std of the output-layer kernel relative to LeCun-normal
        (``std = output_kernel_scale / sqrt(fan_in)``); small values start the policy at the
        middle of every output range.
    """

    hidden_sizes: Sequence[int] = (32, 32, 32, 32)
    num_outputs: int = 45
    output_kernel_scale: float = 0.01

    @nn.compact
    def __call__(self, obs: jax.Array) -> jax.Array:
        """Maps normalised ``obs [..., 12]`` to sigmoid outputs ``[..., num_outputs]`` in (0, 1)."""
        x = obs
        for i, width in enumerate(self.hidden_sizes):
            x = nn.Dense(
                width,
                kernel_init=nn.initializers.variance_scaling(2.0, "fan_in", "truncated_normal"),
                bias_init=nn.initializers.zeros,
                name=f"hidden_{i}",
            )(x)
            x = nn.relu(x)
        x = nn.Dense(
            self.num_outputs,
            kernel_init=nn.initializers.variance_scaling(
                self.output_kernel_scale**2, "fan_in", "truncated_normal"
            ),
            bias_init=nn.initializers.zeros,
            name="output",
        )(x)
        return nn.sigmoid(x)


def init_params(key: jax.Array, network: HZDPolicyNetwork) -> dict:
    """Initialises the network; returns the flax variables dict ``{"params": ...}``."""
    return network.init(key, jnp.zeros((NUM_OBS,), jnp.float32))


def count_params(params) -> int:
    """Total number of scalars in a parameter pytree (5069 for the default network)."""
    return int(sum(np.size(x) for x in jax.tree_util.tree_leaves(params)))


def flatten_params(params) -> tuple[jax.Array, Callable]:
    """Flattens a parameter pytree into one vector ``[P]`` (P = 5069 by default).

    Returns:
      ``(flat, unravel)`` where ``unravel(flat)`` rebuilds the pytree (``ravel_pytree``).
    """
    flat, unravel = ravel_pytree(params)
    return flat, unravel


def unflatten_params(flat: jax.Array, unravel: Callable):
    """Rebuilds the parameter pytree from ``flat [P]`` with the ``unravel`` from
    :func:`flatten_params`. Jittable / vmappable over a population of flat vectors."""
    return unravel(flat)


# --------------------------------------------------------------------------------------------
# Input normalisation
# --------------------------------------------------------------------------------------------


@struct.dataclass
class ObservationNormalizer:
    """Fixed affine input normalisation ``(obs - offset) / scale``, then clip to ``±clip``.

    Attributes:
      offset: ``[12]`` in the units of each input (m/s, rad, rad/s).
      scale: ``[12]`` positive, same units.
      clip: static bound on the normalised inputs (``None`` for no clipping).
    """

    offset: jax.Array
    scale: jax.Array
    clip: float | None = struct.field(pytree_node=False, default=10.0)


def default_observation_normalizer(clip: float | None = 10.0) -> ObservationNormalizer:
    """Zero offsets and the scales in ``DEFAULT_OBS_SCALE`` (see module docstring)."""
    return ObservationNormalizer(
        offset=jnp.zeros((NUM_OBS,), jnp.float32),
        scale=jnp.asarray(DEFAULT_OBS_SCALE, jnp.float32),
        clip=clip,
    )


def normalize_observation(normalizer: ObservationNormalizer, obs: jax.Array) -> jax.Array:
    """Normalises ``obs [..., 12]`` -> ``[..., 12]`` (dimensionless)."""
    x = (obs - normalizer.offset) / normalizer.scale
    if normalizer.clip is not None:
        x = jnp.clip(x, -normalizer.clip, normalizer.clip)
    return x


# --------------------------------------------------------------------------------------------
# Output scaling and decoding
# --------------------------------------------------------------------------------------------


@struct.dataclass
class OutputScaling:
    """Affine map of the sigmoid outputs: ``value = lower + y * (upper - lower)``.

    Attributes:
      lower: ``[num_outputs]`` lower bounds (rad for Bézier coefficients, unitless gains).
      upper: ``[num_outputs]`` upper bounds, ``upper >= lower``.
    """

    lower: jax.Array
    upper: jax.Array

    @property
    def midpoint(self) -> jax.Array:
        """``[num_outputs]`` value produced by ``y = 0.5``."""
        return 0.5 * (self.lower + self.upper)


def _range_pair(r, name) -> np.ndarray:
    r = np.asarray(r, dtype=np.float64)
    if r.shape != (2, 2) or np.any(r[:, 1] < r[:, 0]):
        raise ValueError(f"{name} must be ((lo, hi), (lo, hi)) with lo <= hi, got {r.tolist()}")
    return r


def default_output_scaling(
    nominal_alpha,
    alpha_halfwidth_rad,
    kd_scale_range=(0.5, 2.0),
    kfp_range=((0.0, 0.6), (0.0, 0.6)),
    kt_range=((0.0, 1.5), (0.0, 1.5)),
    clip_to_joint_range=True,
) -> OutputScaling:
    """Builds output bounds around a nominal gait.

    Bézier-coefficient bounds are ``nominal_alpha ± alpha_halfwidth_rad``, clipped into
    ``constants.LEFT_MOTOR_RANGE_RAD`` (stance rows 0-4 and swing rows 5-9 both use the left
    ranges) when ``clip_to_joint_range``, so the range midpoint equals the nominal wherever no
    clipping happens. Without clipping the midpoint is always the nominal; a coefficient may
    then lie past a joint limit (the controller clips its joint targets, not its coefficients).

    Args:
      nominal_alpha: ``[10, M+1]`` nominal Bézier coefficients (rad), rows as in the module doc.
      alpha_halfwidth_rad: half-width (rad, >= 0); scalar, ``[10]`` (per joint) or
        ``[10, M+1]``.
      kd_scale_range: ``(lo, hi)`` of the derivative-gain scale.
      kfp_range: ``((lo, hi) sagittal, (lo, hi) lateral)`` foot-placement gains.
      kt_range: ``((lo, hi) pitch, (lo, hi) roll)`` torso-regulation gains.

    Returns:
      :class:`OutputScaling` with float32 ``[10 * (M + 1) + 5]`` leaves.
    """
    nominal = np.asarray(nominal_alpha, dtype=np.float64)
    if nominal.ndim != 2 or nominal.shape[0] != NUM_HZD_JOINTS or nominal.shape[1] < 2:
        raise ValueError(f"nominal_alpha must be [10, M+1] with M >= 1, got {nominal.shape}")
    hw = np.asarray(alpha_halfwidth_rad, dtype=np.float64)
    if hw.ndim == 1:
        hw = hw[:, None]
    hw = np.broadcast_to(hw, nominal.shape)
    if np.any(hw < 0):
        raise ValueError("alpha_halfwidth_rad must be >= 0")
    joint_range = np.concatenate([constants.LEFT_MOTOR_RANGE_RAD] * 2, axis=0)  # [10, 2]
    lo_j, hi_j = joint_range[:, :1], joint_range[:, 1:]
    a_lo, a_hi = nominal - hw, nominal + hw
    if clip_to_joint_range:
        a_lo, a_hi = np.clip(a_lo, lo_j, hi_j), np.clip(a_hi, lo_j, hi_j)

    kd = np.asarray(kd_scale_range, dtype=np.float64)
    if kd.shape != (2,) or kd[1] < kd[0]:
        raise ValueError(f"kd_scale_range must be (lo, hi) with lo <= hi, got {kd.tolist()}")
    kfp = _range_pair(kfp_range, "kfp_range")
    kt = _range_pair(kt_range, "kt_range")
    lower = np.concatenate([a_lo.reshape(-1), kd[:1], kfp[:, 0], kt[:, 0]])
    upper = np.concatenate([a_hi.reshape(-1), kd[1:], kfp[:, 1], kt[:, 1]])
    return OutputScaling(
        lower=jnp.asarray(lower, jnp.float32), upper=jnp.asarray(upper, jnp.float32)
    )


@struct.dataclass
class PolicyOutput:
    """Decoded policy outputs (physical units); batch dims ``[...]`` follow the input.

    Attributes:
      alpha: ``[..., 10, M+1]`` Bézier coefficients (rad), rows stance 0-4 then swing 5-9.
      kd_scale: ``[...]`` PD derivative-gain scale (unitless).
      kfp: ``[..., 2]`` foot-placement gains (sagittal, lateral).
      kt: ``[..., 2]`` torso-regulation gains (pitch, roll).
    """

    alpha: jax.Array
    kd_scale: jax.Array
    kfp: jax.Array
    kt: jax.Array


def scale_outputs(y: jax.Array, scaling: OutputScaling) -> jax.Array:
    """Maps sigmoid outputs ``y [..., n]`` in ``[0, 1]`` to ``lower + y * (upper - lower)``."""
    return scaling.lower + y * (scaling.upper - scaling.lower)


def decode_outputs(y: jax.Array, scaling: OutputScaling, bezier_degree: int = 3) -> PolicyOutput:
    """Scales and splits raw sigmoid outputs.

    Args:
      y: ``[..., 10 * (M + 1) + 5]`` network outputs in ``[0, 1]``.
      scaling: bounds of matching size.
      bezier_degree: static ``M``.

    Returns:
      :class:`PolicyOutput` with ``alpha [..., 10, M+1]``, ``kd_scale [...]``, ``kfp [..., 2]``,
      ``kt [..., 2]``.
    """
    n = num_outputs(bezier_degree)
    if y.shape[-1] != n or scaling.lower.shape[-1] != n:
        raise ValueError(
            f"expected {n} outputs for degree {bezier_degree}, got y {y.shape}, "
            f"scaling {scaling.lower.shape}"
        )
    v = scale_outputs(y, scaling)
    na = NUM_HZD_JOINTS * (bezier_degree + 1)
    alpha = v[..., :na].reshape(*v.shape[:-1], NUM_HZD_JOINTS, bezier_degree + 1)
    return PolicyOutput(
        alpha=alpha,
        kd_scale=v[..., na],
        kfp=v[..., na + 1 : na + 3],
        kt=v[..., na + 3 : na + 5],
    )


def encode_outputs(out: PolicyOutput, scaling: OutputScaling) -> jax.Array:
    """Inverse of :func:`decode_outputs`: physical values -> ``y [..., n]`` (zero-width ranges
    map to 0.5). Useful e.g. to check or fit a target gait; not clipped to ``[0, 1]``."""
    batch = out.kd_scale.shape
    v = jnp.concatenate(
        [out.alpha.reshape(*batch, -1), out.kd_scale[..., None], out.kfp, out.kt], axis=-1
    )
    width = scaling.upper - scaling.lower
    safe = jnp.where(width > 0, width, 1.0)
    return jnp.where(width > 0, (v - scaling.lower) / safe, 0.5)


def make_policy_fn(
    network: HZDPolicyNetwork,
    scaling: OutputScaling,
    normalizer: ObservationNormalizer,
) -> Callable[[dict, jax.Array], PolicyOutput]:
    """Returns the pure ``apply(params, obs [..., 12]) -> PolicyOutput``.

    ``params`` is the flax variables dict from :func:`init_params` (or
    ``unflatten_params(flat, unravel)``). ``scaling`` and ``normalizer`` are closed over as
    constants. The Bézier degree is inferred from ``network.num_outputs``.
    """
    degree = bezier_degree_from_num_outputs(network.num_outputs)
    if scaling.lower.shape[-1] != network.num_outputs:
        raise ValueError(
            f"scaling has {scaling.lower.shape[-1]} outputs, network {network.num_outputs}"
        )

    def apply(params: dict, obs: jax.Array) -> PolicyOutput:
        x = normalize_observation(normalizer, jnp.asarray(obs, jnp.float32))
        y = network.apply(params, x)
        return decode_outputs(y, scaling, degree)

    return apply
