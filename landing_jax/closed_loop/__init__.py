"""The closed loop: a pipeline of named stages integrated with fixed-step RK4 under ``lax.scan``.

One step of one sample (docs/model/integration.md)::

    environment (sea, wind) -> sensing -> estimation -> control -> actuators -> rigid body   [vector field, RK4]
        -> contact (touchdown) -> events (divergence, freezing, the mission's descent trigger)  [after the step]

Each stage is a module of this package, a pure function with its own parameters and state pytree:

=================  =====================================================  ================================
stage              module                                                 state (``LoopState`` field)
=================  =====================================================  ================================
environment        ``environment`` (vessel under waves, relative motion,  ``vessel``, ``wind``
                   wind and turbulence)
sensing            ``sensing`` (perfect measurement)                      --
estimation         ``estimation`` (none: the estimate is the measurement)  --
control            ``control`` (the registered controllers' laws)         ``approach``, ``descent``
actuators          ``actuators`` (instant)                                --
rigid body         ``rigid_body`` (eqs. (1)-(2))                          ``quad``
contact            ``contact`` (the interpolated ``z_touchdown`` crossing) ``StepCarry.touchdown``
events             ``events`` (divergence, descent triggers)              ``StepCarry`` phase, dwell, quiet
=================  =====================================================  ================================

``pipeline.stages(settings)`` selects the vector field's stages from the configuration (the paper's is the ideal
choice of each: instant actuators, a controller evaluated continuously, perfect measurement);
``pipeline.insert_before``, ``insert_after`` and ``replace_fn`` build other pipelines, which
``pipeline.vector_field(settings, pipeline=...)`` integrates. ``parameters.build`` turns a configuration into the
array ``Params`` and static ``Settings`` (``state``); ``sampling`` derives a sample's randomness from the master
seed and its global index; ``rollout`` runs samples (``rollout``, ``rollout_batch``, ``rollout_checkpointed``).
Everything acts on ONE sample (batching by the caller with ``jax.vmap``) except ``rollout_batch``, the engine's
loop, which vmaps the per-sample step itself so that it can pick the controllers for the whole batch.
"""

from landing_jax.closed_loop.contact import crossing, relative_state
from landing_jax.closed_loop.events import quiescence_ready
from landing_jax.closed_loop.parameters import (
    PAPER_CONTROLLERS,
    build,
    controller_gains,
    rao_table,
    sea_description,
    sea_parameters,
)
from landing_jax.closed_loop.pipeline import (
    Stage,
    initial_state,
    insert_after,
    insert_before,
    replace_fn,
    stages,
    vector_field,
)
from landing_jax.closed_loop.rollout import (
    finish_step,
    integrate_step,
    make_stepper,
    outcome_of,
    rollout,
    rollout_batch,
    rollout_checkpointed,
    rollout_outcome,
    sample_start,
    step_is_active,
)
from landing_jax.closed_loop.sampling import (
    disperse,
    draw_wave_phase,
    lines_key,
    sample_components,
    sample_keys,
    step_noise,
    with_lines,
)
from landing_jax.closed_loop.sensing import measurements
from landing_jax.closed_loop.state import (
    DIVERGED,
    DIVERGENCE_DEPTH_M,
    DIVERGENCE_TILT_RAD,
    LANDED,
    RANDOM_DTYPE,
    RUNNING,
    STATUS_NAMES,
    Diagnostics,
    Dispersion,
    InitialConditions,
    InitialEstimates,
    LoopState,
    MissionParams,
    Outcome,
    Params,
    SampleContext,
    Settings,
    StepCarry,
    Touchdown,
    loop_arrays,
    to_soa,
)
from landing_jax.closed_loop.xla import compiler_options, materialize, runtime_false

__all__ = [
    "DIVERGED", "DIVERGENCE_DEPTH_M", "DIVERGENCE_TILT_RAD", "LANDED", "PAPER_CONTROLLERS", "RANDOM_DTYPE",
    "RUNNING", "STATUS_NAMES", "Diagnostics", "Dispersion", "InitialConditions", "InitialEstimates", "LoopState",
    "MissionParams", "Outcome", "Params", "SampleContext", "Settings", "Stage", "StepCarry", "Touchdown", "build",
    "compiler_options", "controller_gains", "crossing", "disperse", "draw_wave_phase", "finish_step",
    "initial_state", "insert_after", "insert_before", "integrate_step", "lines_key", "loop_arrays",
    "make_stepper", "materialize", "measurements", "outcome_of", "quiescence_ready", "rao_table",
    "relative_state", "replace_fn", "rollout", "rollout_batch", "rollout_checkpointed", "rollout_outcome",
    "runtime_false", "sample_components", "sample_keys", "sample_start", "sea_description", "sea_parameters",
    "stages", "step_is_active", "step_noise", "to_soa", "vector_field", "with_lines",
]
