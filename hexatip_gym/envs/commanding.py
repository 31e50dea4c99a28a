"""The recovery command of :class:`~hexatip_gym.envs.base.HexapodEnv` (§4.2–4.3 and issue #13): accepting
a command (leg move and/or posture), the touchdown search and the §4.3 stability-cone window.  A mixin
of the env: it uses the env's simulator, sensors, controller, scorer and bookkeeping."""
from __future__ import annotations

from hexatip_gym.commands import GAIT_RESUME, GAIT_STOP, RecoveryCommand
from hexatip_gym.envs.recovery import command_gate, plan_foothold, plan_posture, start_swing


class RecoveryCommandMixin:
    # ============================================================================== the recovery command
    def _command(self, cmd: RecoveryCommand) -> dict:
        """Accept, reject or ignore a command (issue #13's rules, documented in tip_env.py)."""
        leg, book = cmd.leg, self.book
        if cmd.gait == GAIT_RESUME:
            return self._resume(cmd)
        if ignored := command_gate(book, self.max_recoveries, self.swing, self.sim.time, self.control):
            return {"command": ignored}
        if leg is not None and self.stance[leg]:
            return {"command": "rejected", "action_rejected": f"leg {leg + 1} is a stance leg"}
        running = self.driver.gait_running
        if cmd.gait == GAIT_STOP and leg is None and not running:
            return {"command": "rejected", "action_rejected": "no running gait to stop (job: hold, or stopped already)"}
        if cmd.posture is not None and running and leg is None and cmd.gait != GAIT_STOP and self.gait_action:
            # the gait's swing plan is for the body's nominal height and place: a real controller re-plans
            # it for a new posture; this one does not, so the posture waits for the gait to stop.  Without
            # the gait action (the suites before issue #22) such a posture is accepted as it was, though the
            # running gait overwrites the references it shifts (so it does nearly nothing): the v3 records
            return {"command": "rejected", "action_rejected": "a posture change needs the gait stopped "
                                                              "(give it with a leg command or gait = 1)"}
        feet = self.sensors.last.feet
        delta, events = plan_posture(book, self.legs, self.controller.p_ref, self.stance, cmd.posture)
        target = None
        if leg is not None:
            # the foothold on the ground as it will lie under the body after the posture change
            plan = plan_foothold(self.robot, feet - delta, self.stance, leg, cmd.foothold, self.rho)
            if isinstance(plan, str):
                return {"command": "rejected", "action_rejected": plan}
            target, normal = plan
        t = self.sim.time
        if not self.commanded:
            self.scorer.on_trigger(t, None if leg is None else leg + 1, target, cmd.swing_time if leg is not None else None)
            if self.counterfactual:
                # lazy (hexatip_gym.envs.counterfactual): the trigger state and a copy of the episode's
                # noise stream (no draw), rolled out at the episode's end: a real no-intervention rerun
                self._cf_pending = (self.save_state(), self.np_random.bit_generator.state)
        self.commanded = True
        book.n_commands += 1
        self.scorer.on_command({"t": t, "leg": None if leg is None else leg + 1,
                         "target": None if target is None else target.tolist(),
                         "swing_time": cmd.swing_time if leg is not None else None,
                         "posture": events.get("posture_applied")})
        if cmd.posture is not None:
            book.posture.command(book.posture.offset + delta, t, cmd.posture_time)
        if leg is not None:
            self.swing = start_swing(leg, t, cmd.swing_time, feet[leg].copy(), target, normal)
            self.driver.on_recovery(leg, t, self.controller)
            events["target_foothold_body"] = target.tolist()
        elif cmd.gait == GAIT_STOP:
            self.driver.on_recovery(None, t, self.controller)
            events["gait"] = "stopped"
        events["command"] = "accepted"
        if self.extended:
            events["commands_left"] = self.max_recoveries - book.n_commands
        return events

    def _resume(self, cmd: RecoveryCommand) -> dict:
        """Issue #22: restart the stopped gait (alone: not with a leg or posture command; not while a
        recovery leg is in the air or the posture is moving)."""
        def no(why):
            return {"resume": "rejected", "action_rejected": why}
        if cmd.leg is not None or cmd.posture is not None:
            return no("a resume comes alone (no leg or posture command with it)")
        if self.swing is not None and self.swing.in_air and not self.swing.search_failed(self.sim.time, self.control):
            return no(f"leg {self.swing.leg + 1} has not touched down yet")
        if self.book.posture.moving:
            return no("the posture change is still under way")
        why = self.driver.on_resume(self.sim.time, self.sensors.last, self.stance)
        if why is not None:
            return no(why)
        if self.swing is not None and not self.swing.in_air:
            self.swing = None        # the landed recovery leg is one of the gait's stance legs again
        self.controller.set_cone(False)
        return {"resume": "accepted"}

    def _update_swing(self, events: dict) -> None:
        sw, c, t = self.swing, self.controller, self.sim.time
        if self._posture_done:
            self._posture_done = False
            events["posture_done"] = self.book.posture.offset.tolist()
            if sw is None and self.scorer.t_touchdown is None:
                self.scorer.on_touchdown(t)     # a posture-only first command: its window starts here
        # §4.3: the cone shapes the force distribution right after an adjustment leg lands
        if c.cone_active and self.book.t_cone is not None and t - self.book.t_cone > self.post_window_s:
            c.set_cone(False)
        if sw is None or sw.touchdown:
            return
        rd = self.sensors.last
        if sw.touches(rd.force[sw.leg], self.control):
            sw.touchdown = True
            self.stance[sw.leg] = True
            self.sim.set_stance(self.stance)
            c.set_reference(sw.leg, rd.feet[sw.leg])
            c.set_cone(self.stability_cone)      # §4.3: QP with the stability cone
            self.book.t_cone = t
            if self.scorer.t_touchdown is None:
                self.scorer.on_touchdown(t)
            events["touchdown"] = sw.leg + 1
        elif sw.search_failed(t, self.control):
            events["touchdown_failed"] = sw.leg + 1
