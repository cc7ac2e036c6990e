# Copyright 2026 The kobuki_mrac authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
Hardening, item 4: parameters are bounded, invalid batches change nothing, gains change smoothly.

The walk covers every parameter every node declares (rclpy's own ``use_sim_time`` and
``start_type_description_service`` included): each has a range in its descriptor, a set of
values or an element range stated in ``additional_constraints`` (and enforced), is a bool, or
is read-only; and each is then probed with a value outside what it allows.
"""

import math

import pytest
from test_nodes_ros import _executor, _kobuki, _spin_until, ctx  # noqa: F401 (ctx: fixture)

pytestmark = pytest.mark.ros

#: parameters that fix what a node is (its structure): read-only
STRUCTURAL = {
    'trajectory_generator': ['trajectory', 'lemniscate.amplitude', 'lemniscate.period_s',
                             'control_period', 'preview', 'autostart', 'frame_id',
                             'path_step'],
    'kinematic_controller': ['controller', 'dfl.velocity_source', 'limits.v_max',
                             'limits.w_max', 'limits.a_max', 'control_period',
                             'input.odom_frame', 'input.base_frame'],
    'mrac_compensator': ['enable_stamped_cmd_vel', 'frame_id', 'theta0', 'limits.v_max',
                         'limits.w_max', 'limits.alpha_min', 'control_period',
                         'input.odom_frame', 'input.base_frame'],
    'fake_kobuki': ['theta_change.time', 'theta_change.theta', 'disturbances.time',
                    'disturbances.dv', 'disturbances.dw', 'seed', 'start_pose',
                    'control_period', 'limits.v_max', 'limits.w_max', 'limits.a_min',
                    'enable_stamped_cmd_vel', 'lockstep', 'lockstep_autostart',
                    'lockstep_subscribers', 'odom_frame', 'base_frame',
                    'wheel_left_joint_name', 'wheel_right_joint_name'],
}


@pytest.fixture
def nodes(ctx):  # noqa: F811
    """Yield the four nodes with their defaults (not spinning)."""
    from kobuki_mrac.nodes.fake_kobuki import FakeKobuki
    from kobuki_mrac.nodes.kinematic_controller import KinematicControllerNode
    from kobuki_mrac.nodes.mrac_compensator import MracCompensatorNode
    from kobuki_mrac.nodes.trajectory_generator import TrajectoryGenerator
    made = {}
    try:
        for cls in (TrajectoryGenerator, KinematicControllerNode, MracCompensatorNode,
                    FakeKobuki):
            n = cls(context=ctx)
            made[n.get_name()] = n
        yield made
    finally:
        for n in made.values():
            n.destroy_node()


def _all(node):
    names = sorted(node.list_parameters([], 0).names)
    return list(zip(names, node.get_parameters(names), node.describe_parameters(names)))


def _wrong_type(p):
    from rclpy.parameter import Parameter
    return 'x' if p.type_ != Parameter.Type.STRING else 1.5


def _outside(p, d):
    """Return a value of the right type that the parameter must not take, or None."""
    from rclpy.parameter import Parameter
    if d.floating_point_range:
        return d.floating_point_range[0].to_value * 2.0 + 1.0
    if d.integer_range:
        return d.integer_range[0].to_value * 2 + 1
    if p.type_ == Parameter.Type.STRING and 'one of' in d.additional_constraints:
        return 'no-such-value'
    if p.type_ == Parameter.Type.DOUBLE_ARRAY:
        if 'each in [' in d.additional_constraints:
            hi = float(d.additional_constraints.split(', ')[-1].rstrip(']'))
            return [hi * 2.0 + 1.0] * len(p.value)
        return list(p.value) + [0.0]  # wrong length
    return None


def test_every_parameter_is_bounded_and_a_value_outside_is_rejected(nodes):
    from rclpy.parameter import Parameter
    seen = 0
    for node_name, node in nodes.items():
        for name, p, d in _all(node):
            seen += 1
            what = f'{node_name}.{name}'
            bounded = (d.read_only or p.type_ == Parameter.Type.BOOL
                       or bool(d.floating_point_range) or bool(d.integer_range)
                       or bool(d.additional_constraints))
            assert bounded, f'{what} has no range, no set of values and is writable'
            if p.type_ in (Parameter.Type.DOUBLE, Parameter.Type.INTEGER) and not (
                    name == 'start_type_description_service' or name.startswith('qos_')):
                # read-only ones too: the descriptor is what `ros2 param describe` shows
                assert d.floating_point_range or d.integer_range, f'{what}: no range'
            if p.type_ == Parameter.Type.STRING and not d.read_only:
                assert 'one of' in d.additional_constraints, what
            if p.type_ == Parameter.Type.DOUBLE_ARRAY:
                assert (f'{len(p.value)} values' in d.additional_constraints
                        or 'one or more values' in d.additional_constraints), what
            if name in ('use_sim_time', 'start_type_description_service'):
                continue  # rclpy's own
            before = node.get_parameter(name).value
            r = node.set_parameters([Parameter(name, value=_wrong_type(p))])[0]
            assert not r.successful and r.reason, what
            bad = _outside(p, d)
            if d.read_only:
                bad = bad if bad is not None else (not p.value if p.type_ ==
                                                   Parameter.Type.BOOL else p.value)
                r = node.set_parameters([Parameter(name, value=bad)])[0]
                assert not r.successful and 'read-only' in r.reason, (what, r.reason)
            elif bad is not None:
                r = node.set_parameters([Parameter(name, value=bad)])[0]
                assert not r.successful and r.reason, (what, bad)
                assert name.split('.')[-1] in r.reason or 'range' in r.reason, (what, r.reason)
            after = node.get_parameter(name).value
            assert (list(after) if isinstance(after, (list, tuple)) else after) == \
                (list(before) if isinstance(before, (list, tuple)) else before), what
    assert seen >= 134  # the walk covered the nodes: 126 of ours + 2 of rclpy's per node


def test_structural_parameters_are_read_only(nodes):
    for node_name, names in STRUCTURAL.items():
        node = nodes[node_name]
        for name, d in zip(names, node.describe_parameters(names)):
            assert d.read_only, f'{node_name}.{name} is structural but writable'


@pytest.mark.parametrize('node_name, batch, expect', [
    ('kinematic_controller', {'tangent.b': 5.0, 'tangent.zeta': 0.0}, 'zeta'),
    ('mrac_compensator', {'mrac.sigma': 0.5, 'mrac.a_m': [0.0, 20.0]}, 'a_m'),
    ('mrac_compensator', {'mrac.sigma': 0.5, 'rls.tau_min': 6.0}, 'min < max'),
    ('mrac_compensator', {'mrac.dead_zone': 0.01, 'mrac.gamma': [1.0] * 7}, 'gamma'),
    ('mrac_compensator', {'mode': 'fixed', 'input.jump_distance': 1000.0}, 'jump_distance'),
    ('fake_kobuki', {'gyro_noise': 0.01, 'theta': [0.25, -0.25, 0.0, 1.0, 0.0, 1.0]},
     'theta2'),
    ('fake_kobuki', {'gyro_noise': 0.01, 'velocity_noise': [0.01, 5.0]}, 'velocity_noise'),
    ('trajectory_generator', {'start_delay': 2.0, 'laps': -1}, 'laps'),
])
def test_an_invalid_batch_is_rejected_with_a_reason_and_changes_nothing(
        nodes, node_name, batch, expect):
    from rclpy.parameter import Parameter
    node = nodes[node_name]
    names = sorted(node.list_parameters([], 0).names)
    before = [p.value for p in node.get_parameters(names)]
    config = getattr(node, 'config', getattr(node, '_cfg', None))
    r = node.set_parameters_atomically([Parameter(k, value=v) for k, v in batch.items()])
    assert not r.successful and expect in r.reason, r.reason
    after = [p.value for p in node.get_parameters(names)]
    assert [list(x) if isinstance(x, (list, tuple)) else x for x in after] == \
        [list(x) if isinstance(x, (list, tuple)) else x for x in before]
    assert getattr(node, 'config', getattr(node, '_cfg', None)) is config
    # the valid members alone are accepted
    valid = [Parameter(k, value=v) for k, v in batch.items()
             if k.split('.')[-1] not in r.reason
             and not (k == 'rls.tau_min' or (k == 'theta' and expect == 'theta2'))]
    assert node.set_parameters_atomically(valid).successful


def _run_chain(ctx, changes=None, at_step=1000, steps=1500):  # noqa: F811
    """Run a lockstep chain, apply ``changes`` at ``at_step``; return the commands and u_c."""
    from geometry_msgs.msg import TwistStamped
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    from kobuki_mrac.nodes.chain import build_chain, wait_connected
    from kobuki_mrac.nodes.convert import stamp_to_ns
    chain = build_chain('kobuki-eight', 'mrac', seed=2, record=False, context=ctx,
                        overrides={'fake_kobuki': {**_kobuki(),
                                                   'velocity_noise': [0.005, 0.01]},
                                   'mrac_compensator': {'rls.delay_steps': 1}})
    h = Node('harness', context=ctx)
    cmds = {}
    ucs = {}
    for topic, out in (('cmd_vel', cmds), ('kinematic/cmd_vel', ucs)):
        h.create_subscription(TwistStamped, topic, lambda m, out=out: out.__setitem__(
            stamp_to_ns(m.header.stamp), (m.twist.linear.x, m.twist.angular.z)), 5000)
    ex = _executor(ctx, *chain.nodes, h)
    base = chain.base
    try:
        wait_connected(chain, ex)
        base.start()
        _spin_until(ex, lambda: base.k >= at_step, timeout=120.0)
        for key, values in (changes or {}).items():
            node = getattr(chain, key)
            r = node.set_parameters_atomically([Parameter(k, value=v)
                                                for k, v in values.items()])
            assert r.successful, r.reason
        _spin_until(ex, lambda: len(cmds) >= steps, timeout=120.0)
        assert base.counters.get('lockstep_timeouts', 0) == 0
    finally:
        chain.destroy()
        h.destroy_node()
        ex.shutdown()
    return [cmds[s] for s in sorted(cmds)][:steps], [ucs[s] for s in sorted(ucs)][:steps]


def test_changing_gains_while_running_is_smooth(ctx):  # noqa: F811
    # the robot file's values around the defaults (its gamma is the default 5)
    compensator = {
        'compensator': {'mrac.a_m': [10.0, 10.0], 'mrac.sigma': 0.5, 'mrac.dead_zone': 0.005,
                        'mrac.feedforward': 0.9, 'rls.forgetting': 0.998},
    }
    # and a retune on top: the kinematic law's gains, the adaptation gain doubled (gamma 100 is
    # itself no stable setting on the wheel plant, whatever the switch)
    both = {'compensator': {**compensator['compensator'], 'mrac.gamma': [10.0] * 8},
            'controller': {'tangent.zeta': 1.0, 'tangent.b': 15.0}}
    ref, ref_uc = _run_chain(ctx)
    k0 = 1000

    def steps(cmds):
        return [max(abs(a[0] - b[0]), abs(a[1] - b[1])) for a, b in zip(cmds[1:], cmds)]
    window = slice(k0 - 1, k0 + 24)  # the step into k0 and the 24 after it
    normal = max(steps(ref)[window])
    for label, changes in (('compensator', compensator), ('both', both)):
        new, new_uc = _run_chain(ctx, changes)
        assert new[:k0] == ref[:k0]  # deterministic up to the change
        jump = max(steps(new)[window])
        first = max(abs(new[k0][0] - ref[k0][0]), abs(new[k0][1] - ref[k0][1]))
        # the step the retune itself makes in u_c (the kinematic law's new gains times the
        # tracking error of that instant), over the same half second
        uc_step = max(max(abs(a[0] - b[0]), abs(a[1] - b[1]))
                      for a, b in zip(new_uc[k0 - 1:k0 + 24], ref_uc[k0 - 1:k0 + 24]))
        print(f'gain change ({label}) at t = 20 s: largest period-to-period step over the '
              f'next 0.5 s {jump:.4f} (unchanged run: {normal:.4f}); first command after the '
              f'change {first:.4f} from the unchanged one; u_c moved by up to {uc_step:.4f}')
        # the robot file's values: the model state, the estimate and delta are kept, the new
        # gains only act on the small tracking and model errors of that instant, so the commands
        # of the first 0.1 s after the change stay within 0.005 of the unchanged run's (measured
        # 0.0017; a reference model restarted at the change gives 0.0078, an estimator restarted
        # 0.154). Until 2026-12-22 this asserted the half second's largest step against the
        # unchanged run's over the same half second (0.015 against 0.021 then); once the warm-up
        # held from the first command the unchanged run's half second there was its smoothest
        # (0.0153 against 0.0233 and 0.0225 in the next two) and the changed run's 0.0203: over
        # the 19 half seconds after the change these gains are rougher than the defaults in 7,
        # by up to 25 % (0.0297 against 0.0237, 3.5 s after it), the gains' own roughness and
        # not the switch, which that comparison missed (the reference-model restart: 0.0151).
        # The retune changes u_c at once by the kinematic gain change times the tracking error
        # of that instant (measured up to 0.021) and doubles the adaptation rate; the
        # command-rate feedforward passes a step of u_c on c / beta larger (feedforward 0.9;
        # beta = (1 - alpha) / theta6 ~ 0.2 on the w channel of the estimate, time constant
        # ~0.07 s) plus the step times m: about 5.4 x measured. The compensator adds nothing of
        # its own when its steps, and the first command, stay within 6 x the u_c step plus the
        # unchanged run's largest step (measured 0.108 and 0.113 against 0.140; with the plain
        # law, unit_dc_gain false, the retune met a smaller tracking error: u_c moved by 0.0071,
        # steps 0.044 and 0.030 against 0.061)
        if label == 'compensator':
            apart = max(max(abs(a[0] - b[0]), abs(a[1] - b[1]))
                        for a, b in zip(new[k0:k0 + 5], ref[k0:k0 + 5]))
            assert apart <= 0.005, (label, apart, first, jump, normal)
        else:
            bound = 6.0 * uc_step + normal
            assert jump <= bound and first <= bound, (label, jump, first, bound)
        assert all(math.isfinite(v) and abs(v) <= 0.7 and abs(w) <= math.pi for v, w in new)


def test_a_change_is_logged_with_its_values(nodes, monkeypatch):
    """Every node logs what changed, with the new values (the generator logged nothing)."""
    from rclpy.parameter import Parameter
    changes = {'trajectory_generator': [Parameter('laps', value=2),
                                        Parameter('start_delay', value=1.5)],
               'kinematic_controller': [Parameter('tangent.zeta', value=0.9)],
               'mrac_compensator': [Parameter('mode', value='fixed')],
               'fake_kobuki': [Parameter('gyro_noise', value=0.003)]}
    for name, change in changes.items():
        node = nodes[name]
        lines = []
        logger = node.get_logger()
        monkeypatch.setattr(type(logger), 'info', lambda self, msg, **kw: lines.append(msg))
        assert all(r.successful for r in node.set_parameters(change)), name
        # set_parameters applies (and logs) one at a time
        assert lines == [f'parameters changed: {p.name} = {p.value!r}' for p in change], (
            name, lines)
