"""rclpy plumbing shared by the nodes: parameter declaration from a Spec table, the executor
they spin on, main(), and the exit guard that bounds the DDS teardown."""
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


#: Longest the DDS teardown of a console script may take (s) before :func:`exit_guard` ends
#: the process; a clean one takes well under a second, a few on a loaded host.
TEARDOWN_GRACE_S = 10.0


def exit_guard(seconds, code):
    """Guarantee that this process ends within ``seconds`` with exit ``code``: arm it before
    the DDS teardown of a console script (destroy_node, rclpy.try_shutdown and the
    interpreter's exit), which may hang for good.

    Why: the Fast DDS of the PyPI ROS wheels (3.2, built with GCC 8's libstdc++) waits for
    running participant-listener callbacks with ``condition_variable::wait_until(lock,
    steady_clock::time_point::max())``; that header converts the deadline to the system
    clock, overflows it to a negative time with negative nanoseconds, and
    ``pthread_cond_timedwait`` refuses it with EINVAL without ever unlocking. So
    ``DomainParticipant::set_listener(nullptr)``, which rmw_fastrtps calls when the
    context's last node is destroyed, spins forever holding the participant's mutex if a
    discovery callback is running in a receive thread at that moment, since that callback
    needs the same mutex to finish. It is running when peers leave at the same time (every
    node of a launch or a terminal gets Ctrl-C together), more often on a busy host. The
    spinning thread holds the GIL, so no Python thread can act.

    Hence native means only: ``faulthandler`` dumps every thread's Python stack to stderr
    at ``seconds`` (the report of the hang), and a POSIX timer (``timer_create`` with
    SIGEV_THREAD, glibc on 64-bit Linux) calls libc ``_exit(code)`` in a thread of its own
    half a second later; without such a timer faulthandler itself ends the process, with
    exit code 1. Nothing is undone: call it once the process is on its way out. Returns
    True if the timer was armed.
    """
    import faulthandler
    try:
        faulthandler.dump_traceback_later(seconds, exit=False, file=sys.__stderr__)
    except (AttributeError, ValueError, OSError):       # no usable stderr
        pass
    if _native_exit_timer(seconds + 0.5, code):
        return True
    faulthandler.dump_traceback_later(seconds, exit=True, file=sys.__stderr__)
    return False


_TIMERS = []                   # keep the ctypes objects the armed timers point to


def _native_exit_timer(seconds, code):
    """timer_create(CLOCK_MONOTONIC, SIGEV_THREAD) whose expiry runs ``_exit(code)``: needs
    neither the GIL nor the main thread. False where that is not available."""
    if not sys.platform.startswith('linux'):
        return False
    import ctypes
    if ctypes.sizeof(ctypes.c_void_p) != 8:
        return False

    class SigEvent(ctypes.Structure):      # struct sigevent of glibc, 64-bit: 64 bytes
        _fields_ = [('sigev_value', ctypes.c_void_p), ('sigev_signo', ctypes.c_int),
                    ('sigev_notify', ctypes.c_int), ('function', ctypes.c_void_p),
                    ('attributes', ctypes.c_void_p), ('pad', ctypes.c_int * 8)]

    class TimeSpec(ctypes.Structure):
        _fields_ = [('tv_sec', ctypes.c_long), ('tv_nsec', ctypes.c_long)]

    class ITimerSpec(ctypes.Structure):
        _fields_ = [('it_interval', TimeSpec), ('it_value', TimeSpec)]

    sigev_thread, clock_monotonic = 2, 1
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        exit_fn = ctypes.cast(libc._exit, ctypes.c_void_p).value
        # the notify function gets union sigval by value: _exit reads sival_int = code
        event = SigEvent(sigev_value=int(code) or None, sigev_notify=sigev_thread,
                         function=exit_fn)
        timer = ctypes.c_void_p()
        if libc.timer_create(clock_monotonic, ctypes.byref(event), ctypes.byref(timer)):
            return False
        whole = int(seconds)
        spec = ITimerSpec(it_value=TimeSpec(whole, int((seconds - whole) * 1e9)))
        if libc.timer_settime(timer, 0, ctypes.byref(spec), None):
            return False
    except (OSError, AttributeError, ValueError):
        return False
    _TIMERS.append((event, timer))
    return True


def make_executor(context=None):
    """The executor every gib_ros node spins on (``run_node``), and the one its tests and
    benchmarks spin it on: rclpy's EventsExecutor (``rclpy.experimental``, rclpy 8+), else a
    SingleThreadedExecutor. ``context``: the rclpy Context (None: the default one).

    Why: the SingleThreadedExecutor builds a wait set of every entity of its nodes in Python
    on each ``spin_once``; a simulator node has some 20 (its topics, its services, the six
    parameter services, three timers). The EventsExecutor dispatches from C++ as each event
    arrives. Measured with ``gib_bench --node`` on the 1,340-cell skillet (pose in, height
    field out, both nodes in one process): the README's Benchmarks section gives the figures.

    The recorder (:mod:`gib_ros.ros.record`, also inside ``gib_demo --record``) stays on the
    SingleThreadedExecutor: its subscriptions take the message info with the serialized
    message, and there this EventsExecutor's ``spin_once`` raises ``SystemError: null
    argument to internal routine`` (rclpy 9.1.2).
    """
    from rclpy.executors import SingleThreadedExecutor
    try:
        from rclpy.experimental import EventsExecutor
    except ImportError:            # an rclpy before the EventsExecutor
        return SingleThreadedExecutor(context=context)
    # it calls faulthandler.enable(), which needs a stderr with a file descriptor: under a
    # captured stderr (pytest) hand it the process's own for that moment
    stderr = sys.stderr
    if not _has_fileno(stderr):
        if not _has_fileno(sys.__stderr__):
            return SingleThreadedExecutor(context=context)
        sys.stderr = sys.__stderr__
    try:
        return EventsExecutor(context=context)
    finally:
        sys.stderr = stderr


def _has_fileno(stream):
    try:
        stream.fileno()
    except (AttributeError, ValueError, OSError):   # io.UnsupportedOperation is an OSError
        return False
    return True


#: Longest one ``spin_once`` of :func:`spin` waits for work (s); a shutdown wakes it sooner.
SPIN_ONCE_TIMEOUT_S = 0.1


def spin(executor, context):
    """Run ``executor``'s callbacks until ``context`` shuts down (then rclpy raises
    ExternalShutdownException, as ``rclpy.spin`` does). One ``spin_once`` at a time: the
    EventsExecutor's own ``spin()`` of the PyPI rclpy 9.1.2 neither returns on shutdown nor
    sleeps (a simulator node spinning on it kept a core busy and ignored SIGTERM), while its
    ``spin_once`` does both (test/ros/test_rosutil.py)."""
    while context.ok():
        executor.spin_once(timeout_sec=SPIN_ONCE_TIMEOUT_S)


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
    in a callback, is printed with its traceback and returns 1.

    The teardown that follows (destroy_node, try_shutdown, the interpreter's exit) is
    bounded by :func:`exit_guard`: after TEARDOWN_GRACE_S the process ends with the code
    it was going to return, whatever Fast DDS is doing.
    """
    import signal
    import traceback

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
    code = 0
    try:
        try:
            node = factory()
        except (ParamError, ParameterException) as exc:     # start-up parameters only
            print('%s: error: %s' % (prog, one_line(exc)), file=sys.stderr)
            code = 2
        else:
            if not stopping():
                executor = make_executor(context)
                executor.add_node(node)
                try:
                    spin(executor, context)
                finally:
                    executor.shutdown()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if not stopping():      # not the shutdown race: a real error, keep the traceback
            traceback.print_exc()
            code = 1
    finally:
        sys.stderr.flush()
        exit_guard(TEARDOWN_GRACE_S, code)
        try:
            if node is not None:
                node.destroy_node()
        except Exception:  # noqa: BLE001 - the context may already be gone
            if not stopping():
                raise
        finally:
            rclpy.try_shutdown()
    return code
