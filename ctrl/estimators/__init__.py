"""State estimators: what the law reads instead of the true state (``registry.ESTIMATORS``).

Each estimator turns the measured joint positions (encoder counts converted to radians) and the
u_c held over the last period into ``(q_hat, v_hat)``: ``reset(q0)``, then once per control
period ``update(t, q_meas, u_prev) -> (q_hat, v_hat)``. One file each; the laws read the
estimate through ``armlaws.ctrl.stack.ControllerStack``.
"""
