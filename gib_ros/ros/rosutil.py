"""rclpy plumbing shared by the nodes: parameter declaration from a Spec table, main()."""
import sys

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType)

_TYPES = ((bool, ParameterType.PARAMETER_BOOL), (int, ParameterType.PARAMETER_INTEGER),
          (float, ParameterType.PARAMETER_DOUBLE), (str, ParameterType.PARAMETER_STRING))


def descriptor(spec):
    """ParameterDescriptor (type, description, range, choices, read_only) of a params.Spec."""
    d = ParameterDescriptor(name=spec.name, description=spec.description,
                            read_only=spec.read_only)
    if isinstance(spec.default, list):
        d.type = ParameterType.PARAMETER_DOUBLE_ARRAY
    else:
        d.type = next(t for py, t in _TYPES if isinstance(spec.default, py))
    if spec.range is not None:
        lo, hi = spec.range
        if d.type == ParameterType.PARAMETER_INTEGER:
            d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=0)]
        else:
            d.floating_point_range = [FloatingPointRange(from_value=float(lo),
                                                         to_value=float(hi), step=0.0)]
    if spec.choices:
        d.additional_constraints = 'one of: ' + ', '.join(spec.choices)
    return d


def as_declared_type(param, spec):
    """``param`` (an rclpy Parameter) with an integer value made a float where ``spec``
    declares a float (an integer array where it declares a float list): ROS users type
    ``-p rate_hz:=30``. Anything else is returned as it is (rclpy then checks the type)."""
    from rclpy.parameter import Parameter
    if spec is None:
        return param
    if param.type_ == Parameter.Type.INTEGER and isinstance(spec.default, float):
        return Parameter(param.name, Parameter.Type.DOUBLE, float(param.value))
    if param.type_ == Parameter.Type.INTEGER_ARRAY and isinstance(spec.default, list):
        return Parameter(param.name, Parameter.Type.DOUBLE_ARRAY,
                         [float(v) for v in param.value])
    return param


def declare_specs(node, specs):
    """Declare every parameter of ``specs``; return {name: value} as set (overrides applied).

    An integer override (command line, params file or ``parameter_overrides``) of a float
    parameter is taken as that float. Later ``set_parameters`` calls get the same treatment
    from :func:`accept_integers_for_floats`. A value rclpy refuses raises ParamError naming
    the parameter.
    """
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
    from .params import ParamError
    # rclpy keeps the command-line / file / constructor overrides here (no public accessor);
    # an integer given for a float parameter is replaced by that float before declaring
    given_all = getattr(node, '_parameter_overrides', {})
    values = {}
    for spec in specs:
        given = given_all.get(spec.name)
        if given is not None:
            given_all[spec.name] = as_declared_type(given, spec)
        try:
            p = node.declare_parameter(spec.name, spec.default, descriptor(spec))
        except (InvalidParameterTypeException, InvalidParameterValueException) as exc:
            got = '' if given is None else ', got %r' % (given.value,)
            if isinstance(exc, InvalidParameterTypeException):
                kind = ('a list of floats' if isinstance(spec.default, list)
                        else 'a ' + type(spec.default).__name__)
                raise ParamError(spec.name, 'must be %s%s' % (kind, got)) from None
            if spec.range is not None:
                raise ParamError(spec.name, 'must lie in [%g, %g]%s'
                                 % (spec.range[0], spec.range[1], got)) from None
            raise ParamError(spec.name, one_line(exc)) from None
        values[spec.name] = p.value
    return values


def accept_integers_for_floats(node, specs_by_name):
    """Register a pre-set parameters callback that turns an integer given for a float
    parameter into that float (``ros2 param set /gib_simulator rate_hz 30``)."""
    def pre_set(params):
        return [as_declared_type(p, specs_by_name.get(p.name)) for p in params]
    node.add_pre_set_parameters_callback(pre_set)
    return pre_set


def overrides(values, specs_by_name):
    """rclpy parameter_overrides from a plain dict, values cast to the declared types."""
    from rclpy.parameter import Parameter
    from .params import coerce
    out = []
    for name, value in (values or {}).items():
        spec = specs_by_name.get(name)
        out.append(Parameter(name, value=coerce(name, value, spec)))
    return out


def one_line(exc):
    return ' '.join(str(exc).split()) or type(exc).__name__


def run_node(factory, prog, args=None):
    """rclpy.init, build the node with ``factory()``, spin until Ctrl-C or shutdown.

    A bad parameter while building the node (or a bad ``--ros-args``) prints
    ``<prog>: error: <reason>`` on one line to stderr and returns 2. SIGINT / SIGTERM return
    0 without a traceback. rclpy's own handlers shut the context down (spin then ends with
    ExternalShutdownException); Python's handlers under them only note the signal, so no
    KeyboardInterrupt is raised inside rclpy's internals (where pybind11 turns it into an
    odd RuntimeError). Whatever spin raises once a signal came or the context is down is
    the shutdown race (``failed to initialize wait set: the given context is not valid``, a
    publish on the dead context) and ends the node cleanly. Any other exception, e.g. a bug
    in a callback, propagates with its traceback (exit 1).
    """
    import signal

    import rclpy
    from rclpy.exceptions import ParameterException
    from rclpy.executors import ExternalShutdownException
    from .params import ParamError

    signalled = []

    def note(signum, frame):
        signalled.append(signum)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, note)       # under rclpy's handlers, which chain to these

    context = rclpy.get_default_context()
    try:
        rclpy.init(args=args)
    except Exception as exc:  # bad --ros-args, unreadable params file, ...
        print('%s: error: %s' % (prog, one_line(exc)), file=sys.stderr)
        return 2

    def stopping():
        return bool(signalled) or not context.ok()
    node = None
    try:
        try:
            node = factory()
        except (ParamError, ParameterException) as exc:     # start-up parameters only
            print('%s: error: %s' % (prog, one_line(exc)), file=sys.stderr)
            return 2
        if not stopping():
            rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if not stopping():
            raise                   # not the shutdown race: a real error, keep the traceback
    finally:
        if node is not None:
            try:
                node.destroy_node()
            except Exception:  # noqa: BLE001 - the context may already be gone
                if not stopping():
                    raise
        rclpy.try_shutdown()
    return 0
