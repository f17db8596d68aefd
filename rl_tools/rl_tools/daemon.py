"""daemon start|stop|status: the graph daemon, as ros2cli's, for this project's tools.

One daemon per ROS_DOMAIN_ID holds a DDS participant that has watched the graph since it
started, so that ``topic list``, ``node list``, ``service list``, ``param list`` and the
``lifecycle`` verbs answer from what it has discovered, through clients that matched their
services long ago, instead of discovering the graph anew (rl_tools.front asks it first, and
starts it on first use as ros2cli does). It listens on a Unix socket in a directory only its
user can enter (``$XDG_RUNTIME_DIR``, else ``$TMPDIR`` or /tmp): nothing off this machine, nor
another user, reaches it. It stops on ``daemon stop``, or after ``--idle-timeout`` seconds
without a request (ros2cli's two hours).

The client half (everything but :func:`serve`) imports no rclpy: a warm answer costs the
interpreter's start and a round trip on the socket.
"""
from __future__ import annotations

import argparse
import json
import os
import socket
import sys
import time

from rl_tools.graph import GraphSnapshot, StrictParser
from rl_tools.lifecycle_verbs import CallFailed, no_service

IDLE_TIMEOUT = 2 * 60 * 60   # seconds without a request before the daemon stops (ros2cli's)
START_WAIT = 30.0            # seconds `daemon start` waits for the daemon to answer
STOP_WAIT = 10.0             # seconds `daemon stop` waits for its process to end
# The environment that decides whom a participant discovers: a daemon started with another
# answers for another graph, so a client with a different one does not ask it.
DISCOVERY_VARIABLES = ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_STATIC_PEERS',
                       'ROS_LOCALHOST_ONLY', 'RMW_IMPLEMENTATION',
                       'FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')
PARAMETER_WAIT = 5.0         # seconds the daemon waits for a node's parameter services


class DaemonUnavailable(Exception):
    """No daemon answers for this domain (or it answers for another discovery setting)."""


def domain_id(env=None) -> int:
    return int((os.environ if env is None else env).get('ROS_DOMAIN_ID') or 0)


def discovery_setting(env=None) -> dict:
    env = os.environ if env is None else env
    return {name: env.get(name, '') for name in DISCOVERY_VARIABLES}


def runtime_dir() -> str:
    # (tempfile.gettempdir's first choices, without importing tempfile into a warm call)
    base = os.environ.get('XDG_RUNTIME_DIR') or os.environ.get('TMPDIR') or '/tmp'
    path = os.path.join(base, f'rl_ros2_daemon-{os.getuid()}')
    os.makedirs(path, mode=0o700, exist_ok=True)
    if os.stat(path).st_uid != os.getuid() or os.stat(path).st_mode & 0o077:
        raise DaemonUnavailable(f'{path} is not this user\'s alone: not used')
    return path


def socket_path(domain: int) -> str:
    return os.path.join(runtime_dir(), f'domain_{domain}.sock')


def request(domain: int, method: str, timeout: float = 60.0, **params):
    """The daemon's answer to ``method(**params)``; DaemonUnavailable when none listens."""
    try:
        with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as sock:
            sock.settimeout(timeout)
            sock.connect(socket_path(domain))
            sock.sendall(json.dumps({'method': method, 'params': params}).encode() + b'\n')
            reply = sock.makefile('rb').readline()
    except (OSError, socket.timeout) as exc:
        raise DaemonUnavailable(str(exc)) from None
    if not reply:
        raise DaemonUnavailable('the daemon closed the connection')
    answer = json.loads(reply)
    if 'error' in answer:
        raise RuntimeError(f'graph daemon: {answer["error"]}')
    return answer['result']


def status(domain: int) -> dict | None:
    """The daemon's pid, discovery setting and age; None when none answers."""
    try:
        return request(domain, 'status', timeout=5.0)
    except DaemonUnavailable:
        return None


def lock_path(domain: int) -> str:
    """The file whose lock a domain's daemon holds from before it starts until it ends."""
    return os.path.join(runtime_dir(), f'domain_{domain}.lock')


def lock_held(domain: int) -> bool:
    """Whether a daemon of the domain runs or is starting (it holds the lock)."""
    import fcntl
    try:
        lock = open(lock_path(domain))
    except FileNotFoundError:
        return False
    with lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return True
        fcntl.flock(lock, fcntl.LOCK_UN)
        return False


def spawn(env=None, idle_timeout: float = IDLE_TIMEOUT) -> None:
    """Starts the daemon of the environment's domain, detached (its own session, no terminal),
    and returns at once; nothing when one runs or is starting. The domain's lock is taken
    here and handed to the daemon, so that from now on :func:`stop` sees it, also while it
    is still starting."""
    import fcntl
    import subprocess   # here: a call the daemon answers never spawns it
    env = dict(os.environ if env is None else env)
    domain = domain_id(env)
    lock = open(lock_path(domain), 'a')
    with lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return
        # Closing our descriptor keeps the lock: the daemon's copy of it holds it.
        with open(os.path.join(runtime_dir(), f'domain_{domain}.log'), 'ab') as log:
            subprocess.Popen([sys.executable, '-m', 'rl_tools.daemon', '_serve',
                              '--idle-timeout', str(idle_timeout),
                              '--lock-fd', str(lock.fileno())], env=env, cwd='/',
                             stdin=subprocess.DEVNULL, stdout=log, stderr=log,
                             start_new_session=True, close_fds=True,
                             pass_fds=(lock.fileno(),))


def process_gone(pid: int) -> bool:
    try:
        with open(f'/proc/{pid}/stat') as stat:
            return stat.read().rsplit(')', 1)[1].split()[0] == 'Z'   # a zombie has ended
    except FileNotFoundError:
        return True


def stop(domain: int) -> bool:
    """Stops the domain's daemon and waits for its process to end; whether one ran."""
    running = status(domain)
    deadline = time.monotonic() + START_WAIT
    while running is None and lock_held(domain) and time.monotonic() < deadline:
        time.sleep(0.05)   # starting: it answers once it listens
        running = status(domain)
    if running is None:
        return False
    try:
        request(domain, 'shutdown', timeout=5.0)
    except DaemonUnavailable:
        pass   # it closed the socket as it went
    deadline = time.monotonic() + STOP_WAIT
    while not process_gone(running['pid']):
        if time.monotonic() >= deadline:
            os.kill(running['pid'], 9)   # it did not end: it must not outlive the stop
            break
        time.sleep(0.05)
    return True


def answering(args, env=None) -> int | None:
    """The domain whose daemon answers this call; None when none of this discovery setting
    does (then one is started, unless ``--no-daemon``, for the next call)."""
    if args.no_daemon:
        return None
    domain = domain_id(env)
    running = status(domain)
    if running is None:
        try:
            spawn(env)
        except DaemonUnavailable:
            pass
        return None
    if running['discovery'] != discovery_setting(env):
        print(f'graph daemon: the daemon of domain {domain} runs with another discovery '
              f'setting; not asked (scripts/ros2 daemon stop)', file=sys.stderr)
        return None
    return domain


def settled_graph(domain: int, args) -> GraphSnapshot:
    """The daemon's settled graph for a verb's ``args`` (``--settle``, ``--min-wait``
    counted from the daemon's start, ``--max-wait``)."""
    graph = request(domain, 'graph', settle=args.settle, min_wait=args.min_wait,
                    max_wait=args.max_wait)
    return GraphSnapshot.from_lists(graph['topics'], graph['nodes'], graph['services'])


def ask_graph(args, env=None) -> GraphSnapshot | None:
    """The daemon's settled graph for a list verb's ``args``; None when no daemon answers
    (:func:`answering`)."""
    try:
        domain = answering(args, env)
        return None if domain is None else settled_graph(domain, args)
    except DaemonUnavailable:
        return None


class DaemonLifecycle:
    """The lifecycle access (rl_tools.lifecycle_verbs) through the daemon of ``domain``: its
    clients have long matched the nodes' lifecycle services."""

    def __init__(self, domain: int):
        self.domain = domain

    def ask(self, method: str, timeout: float = 60.0, **params):
        try:
            return request(self.domain, method, timeout=timeout, **params)
        except (DaemonUnavailable, RuntimeError) as exc:   # as the direct path stops
            raise SystemExit(f'lifecycle: {exc}') from None

    def graph(self, args) -> GraphSnapshot:
        try:
            return settled_graph(self.domain, args)
        except (DaemonUnavailable, RuntimeError) as exc:
            raise SystemExit(f'lifecycle: {exc}') from None

    def wait_for_node(self, full_name: str, timeout: float) -> bool:
        return self.ask('wait_for_node', timeout=timeout + START_WAIT, node_name=full_name,
                        seconds=timeout)

    def call(self, full_name: str, service: str, transition_id: int | None = None):
        try:
            answer = request(self.domain, 'lifecycle', node_name=full_name, service=service,
                             transition_id=transition_id)
        except (DaemonUnavailable, RuntimeError) as exc:   # no answer: the node's, or ours
            raise CallFailed(full_name, str(exc)) from None
        if answer is None:
            raise no_service(full_name, service)
        return answer['result']


def daemon_parameters(domain: int):
    """A ``parameters`` callable for graph.print_param_list, through the daemon."""
    def parameters(full_name, prefixes, with_types):
        try:
            answer = request(domain, 'parameters', node_name=full_name,
                             prefixes=list(prefixes), with_types=with_types)
        except (DaemonUnavailable, RuntimeError) as exc:   # as the direct path stops
            raise SystemExit(f'param: {exc}') from None
        return None if answer is None else (answer['names'], answer['types'])
    return parameters


# --- the daemon process ---

def serve(idle_timeout: float, lock_fd: int | None = None) -> int:
    """The daemon: a participant watching the graph, answering on the domain's socket.
    ``lock_fd``: the domain's lock, taken by :func:`spawn`; without it, taken here."""
    import fcntl
    import socketserver
    import threading

    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rcl_interfaces.srv import DescribeParameters, ListParameters
    from rclpy.signals import SignalHandlerOptions

    from rl_tools import lifecycle
    from rl_tools.cli import GraphTool

    domain = domain_id()
    if lock_fd is not None:
        lock = os.fdopen(lock_fd, 'a')   # held since spawn; released at our end
    else:
        lock = open(lock_path(domain), 'a')
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return 0    # this domain's daemon runs already
    path = socket_path(domain)
    if os.path.exists(path):
        os.unlink(path)   # left by a daemon that was killed: we hold the lock
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = GraphTool('_ros2cli_daemon_rl_tools')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    started = time.monotonic()
    state = {'snapshot': node.snapshot(), 'changed': started, 'request': started}
    clients: dict = {}   # service name -> the daemon's client of it
    clients_lock = threading.Lock()
    stopping = threading.Event()
    answered: dict[str, int] = {}   # requests answered, by method (``status`` shows them)

    def watch():
        """Spins (parameter answers) and notes when the graph last changed."""
        while not stopping.is_set():
            executor.spin_once(timeout_sec=0.1)
            current = node.snapshot()
            if current != state['snapshot']:
                state['snapshot'], state['changed'] = current, time.monotonic()
            if time.monotonic() - state['request'] > idle_timeout:
                stopping.set()

    def settled_graph(settle, min_wait, max_wait):
        asked = time.monotonic()
        while True:
            now = time.monotonic()
            if now - asked >= max_wait or (now - started >= min_wait
                                           and now - state['changed'] >= settle):
                graph = state['snapshot']
                return {'topics': graph.topics, 'nodes': graph.nodes,
                        'services': graph.services}
            time.sleep(0.05)

    def wait(future, timeout=PARAMETER_WAIT):
        done = threading.Event()
        future.add_done_callback(lambda _: done.set())
        if not done.wait(timeout):
            raise RuntimeError(f'the node did not answer within {timeout:g} s')
        return future.result()

    def client(service_name, srv_type):
        """The daemon's client of a service, made at the first call and kept: a client
        matches its service once, for good."""
        with clients_lock:
            if service_name not in clients:
                clients[service_name] = node.create_client(srv_type, service_name)
            return clients[service_name]

    def ready(service_client, timeout=PARAMETER_WAIT) -> bool:
        """Whether the client's service is ready; a new client of a service discovered
        long ago is within milliseconds (rclpy's wait_for_service looks every 0.25 s)."""
        deadline = time.monotonic() + timeout
        while not service_client.service_is_ready():
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.005)
        return True

    def parameters(node_name, prefixes, with_types):
        lister = client(f'{node_name}/list_parameters', ListParameters)
        if not ready(lister):
            return None
        names = list(wait(lister.call_async(ListParameters.Request(
            prefixes=list(prefixes)))).result.names)
        types = {}
        if with_types and names:
            describer = client(f'{node_name}/describe_parameters', DescribeParameters)
            if not ready(describer):
                return None
            types = {d.name: d.type for d in wait(describer.call_async(
                DescribeParameters.Request(names=names))).descriptors}
        return {'names': names, 'types': types}

    def wait_for_node(node_name, seconds):
        deadline = time.monotonic() + seconds
        while node_name not in state['snapshot'].node_names(include_hidden=True):
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.02)
        return True

    def lifecycle_call(node_name, service, transition_id=None):
        """{'result': the answer as lifecycle.SERVICES gives it}; None when the node has
        no such service."""
        srv_type, make_request, answer = lifecycle.SERVICES[service]
        service_client = client(f'{node_name}/{service}', srv_type)
        if not ready(service_client):
            return None
        return {'result': answer(wait(service_client.call_async(make_request(transition_id))))}

    methods = {
        'status': lambda: {'pid': os.getpid(), 'domain': domain,
                           'discovery': discovery_setting(),
                           'age': time.monotonic() - started, 'answered': dict(answered)},
        'graph': settled_graph,
        'parameters': parameters,
        'wait_for_node': wait_for_node,
        'lifecycle': lifecycle_call,
        'shutdown': lambda: stopping.set(),
    }

    class Handler(socketserver.StreamRequestHandler):
        def handle(self):
            state['request'] = time.monotonic()
            try:
                call = json.loads(self.rfile.readline())
                answer = {'result': methods[call['method']](**call.get('params', {}))}
                answered[call['method']] = answered.get(call['method'], 0) + 1
            except Exception as exc:  # noqa: BLE001 - any failure is the caller's answer
                answer = {'error': f'{type(exc).__name__}: {exc}'}
            self.wfile.write(json.dumps(answer).encode() + b'\n')

    class Server(socketserver.ThreadingMixIn, socketserver.UnixStreamServer):
        daemon_threads = True

    server = Server(path, Handler)
    os.chmod(path, 0o600)
    threading.Thread(target=server.serve_forever, kwargs={'poll_interval': 0.1},
                     daemon=True).start()
    try:
        watch()
    finally:
        server.shutdown()
        server.server_close()
        os.unlink(path)
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def build_parser() -> StrictParser:
    parser = StrictParser(prog='daemon', description=__doc__,
                          formatter_class=argparse.RawDescriptionHelpFormatter)
    verbs = parser.add_subparsers(dest='verb', required=True, parser_class=StrictParser)
    start = verbs.add_parser('start', help='start the daemon of this ROS_DOMAIN_ID')
    start.add_argument('--idle-timeout', type=float, default=IDLE_TIMEOUT,
                       help=f'seconds without a request before it stops (default '
                            f'{IDLE_TIMEOUT})')
    verbs.add_parser('stop', help='stop the daemon of this ROS_DOMAIN_ID')
    verbs.add_parser('status', help='whether the daemon of this ROS_DOMAIN_ID runs')
    serve_parser = verbs.add_parser('_serve')
    serve_parser.add_argument('--idle-timeout', type=float, default=IDLE_TIMEOUT)
    serve_parser.add_argument('--lock-fd', type=int, default=None)
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(sys.argv[1:] if argv is None else argv)
    domain = domain_id()
    if args.verb == '_serve':
        return serve(args.idle_timeout, args.lock_fd)
    if args.verb == 'status':
        print('The daemon is running' if status(domain) else 'The daemon is not running')
        return 0
    if args.verb == 'stop':
        print('The daemon has been stopped' if stop(domain) else 'The daemon is not running')
        return 0
    if status(domain):
        print('The daemon is already running')
        return 0
    spawn(idle_timeout=args.idle_timeout)
    deadline = time.monotonic() + START_WAIT
    while status(domain) is None:
        if time.monotonic() >= deadline:
            print(f'daemon: it did not answer within {START_WAIT:g} s (its log: '
                  f'{os.path.join(runtime_dir(), f"domain_{domain}.log")})', file=sys.stderr)
            return 1
        time.sleep(0.1)
    print('The daemon has been started')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
