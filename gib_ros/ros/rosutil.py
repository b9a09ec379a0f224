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


def declare_specs(node, specs):
    """Declare every parameter of ``specs``; return {name: value} as set (overrides applied)."""
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
    from .params import ParamError
    values = {}
    for spec in specs:
        try:
            p = node.declare_parameter(spec.name, spec.default, descriptor(spec))
        except (InvalidParameterTypeException, InvalidParameterValueException) as exc:
            given = getattr(node, '_parameter_overrides', {}).get(spec.name)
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

    A bad parameter (or any other start-up failure) prints ``<prog>: error: <reason>`` on
    one line to stderr and returns 2; Ctrl-C / SIGINT / SIGTERM return 0 without a traceback.
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.exceptions import ParameterException
    from .params import ParamError

    try:
        rclpy.init(args=args)
    except Exception as exc:  # bad --ros-args, unreadable params file, ...
        print('%s: error: %s' % (prog, one_line(exc)), file=sys.stderr)
        return 2
    node = None
    rc = 0
    try:
        node = factory()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ParamError, ParameterException, ValueError, OSError) as exc:
        print('%s: error: %s' % (prog, one_line(exc)), file=sys.stderr)
        rc = 2
    finally:
        if node is not None:
            try:
                node.destroy_node()
            except Exception:
                pass
        rclpy.try_shutdown()
    return rc
