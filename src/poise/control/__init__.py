"""Control (thesis ch. 4): LTI analysis on python-control, LQR/LQE, runtime PID and state
feedback, step metrics, capture regions, gain export and the chapter's demonstrations.

- :mod:`~poise.control.lti` — models, poles, stability class, closed loop, Φ(t);
- :mod:`~poise.control.structure` — controllability, observability, PBH modes;
- :mod:`~poise.control.lqr` — LQR/DLQR, Bryson's rule, integral action, placement;
- :mod:`~poise.control.observer` — the Kalman observer gain (LQE/DLQE) for LQG;
- :mod:`~poise.control.pid` — runtime PID;
- :mod:`~poise.control.state_feedback` — runtime state feedback with observer;
- :mod:`~poise.control.metrics` — step and effort metrics (= ``control.step_info``);
- :mod:`~poise.control.capture` — capture region and the physical limit;
- :mod:`~poise.control.export` — gains as JSON and as a C header;
- :mod:`~poise.control.demonstrations` — Figs 11–13 and 17–19 as data;
- :mod:`~poise.control.attitude3d` — three-axis quaternion PD and LQR for the air-bearing
  platform; :mod:`~poise.control.slew` — eigen-axis slews and their metrics;
  :mod:`~poise.control.thruster_slew` — the thesis's bang–coast–bang thruster slew;
  :mod:`~poise.control.momentum` — wheel-momentum unloading by magnetorquers or thrusters;
  :mod:`~poise.control.capture3d` — per-axis margins, gravity stiffness, capture tables.

Sign convention: state feedback is ``u = −K x`` (python-control's); the thesis writes
``u = K x``.
"""

from __future__ import annotations

from poise.control.attitude3d import *  # noqa: F403
from poise.control.attitude3d import __all__ as _att3d_all
from poise.control.capture import *  # noqa: F403
from poise.control.capture import __all__ as _capture_all
from poise.control.capture3d import *  # noqa: F403
from poise.control.capture3d import __all__ as _capture3d_all
from poise.control.demonstrations import *  # noqa: F403
from poise.control.demonstrations import __all__ as _demo_all
from poise.control.errors import *  # noqa: F403
from poise.control.errors import __all__ as _errors_all
from poise.control.export import *  # noqa: F403
from poise.control.export import __all__ as _export_all
from poise.control.lqr import *  # noqa: F403
from poise.control.lqr import __all__ as _lqr_all
from poise.control.lti import *  # noqa: F403
from poise.control.lti import __all__ as _lti_all
from poise.control.metrics import *  # noqa: F403
from poise.control.metrics import __all__ as _metrics_all
from poise.control.momentum import *  # noqa: F403
from poise.control.momentum import __all__ as _momentum_all
from poise.control.observer import *  # noqa: F403
from poise.control.observer import __all__ as _observer_all
from poise.control.pid import *  # noqa: F403
from poise.control.pid import __all__ as _pid_all
from poise.control.slew import *  # noqa: F403
from poise.control.slew import __all__ as _slew_all
from poise.control.state_feedback import *  # noqa: F403
from poise.control.state_feedback import __all__ as _sf_all
from poise.control.structure import *  # noqa: F403
from poise.control.structure import __all__ as _structure_all
from poise.control.thruster_slew import *  # noqa: F403
from poise.control.thruster_slew import __all__ as _thr_all

__all__ = [
    *_errors_all,
    *_lti_all,
    *_structure_all,
    *_lqr_all,
    *_observer_all,
    *_pid_all,
    *_sf_all,
    *_metrics_all,
    *_capture_all,
    *_export_all,
    *_demo_all,
    *_att3d_all,
    *_slew_all,
    *_thr_all,
    *_momentum_all,
    *_capture3d_all,
]
