"""Pure control maths: WAM model (pinocchio) and the cooperative time-varying impedance law.

Conventions (one place for the whole package)
=============================================

Frames (thesis 2.3.1, 2.3.7, Figure 2.2): {S} station (world), {B} an arm's base frame (moves
with its rail along x_B), {T} its tool frame (= the grasp frame), {O} the object frame.
``T_a_b`` is the pose of frame b in frame a (the thesis's ^a_b T), a (4, 4) homogeneous matrix;
``R_a_b`` its rotation. Twists and wrenches are 6-vectors, linear part first:
``[v; ω]`` (m/s, rad/s) and ``[f; μ]`` (N, N·m), expressed in the axes the name says, taken at
the origin of the frame they belong to (tool twist: at the tool origin, and so on).

Gravity acts along -z of the station and base frames (their z axes point up).

Errors (2.22)-(2.26): ``E = X_des - X_act``. The position part is ``d = p_des - p_act``; the
rotation part is the small-angle rotation vector that turns the actual orientation into the
desired one, ``∂ = ½ (n_act × n_des + o_act × o_des + a_act × a_des)`` (B.8), both in {S}.
Rates likewise: ``Ė = [v_des - v_act; ω_des - ω_act]``.

Sign of the law (the thesis is inconsistent): with E defined as above, (2.2) and (2.9) as
printed would push the object *away* from its target. Here every spring and damper restores:
the stiffness force is ``+K(E) E`` per axis (it points from the actual towards the desired pose),
the damping force is ``+K_v Ė``, and an external force on the object appears in the impedance
with the sign that yields to it. The closed loop is
``M_d (Ẍ_des - Ẍ) + K_v Ė + K_p E = -F_ext``, which with the object dynamics (2.4),
``M_0 Ẍ + B_0 = F_ext + F_robot``, gives the total robot force on the object

    F_robot = M_0 [Ẍ_des + M_d⁻¹ (K_v Ė + F_K(E) + F_ext)] + B_0 - F_ext

and with ``M_d = M_0`` (the thesis's choice, our default) ``F_robot = M_0 Ẍ_des + K_v Ė + F_K(E)
+ B_0``: F_ext drops out, so no force sensor is needed. Tests in ``tests/controller`` assert
that the stiffness force restores towards the target.

Generalised forces of the rail (the RTU) are forces along +x_B, N; its coordinate d is the
sled position from its home, m. Joint vectors of the 8-DOF arm-on-rail are ``[d, q1..q7]``.
"""
