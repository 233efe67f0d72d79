from wire import schema
from wire.session import encoding


def test_encoding_names_the_schema():
    assert str(encoding(schema.Command)) == "application/msgpack;glovebox.Command/2"


def test_an_insecure_bus_is_warned_of_once_a_process_for_each_endpoint(capsys):
    """A real Zenoh router on plain tcp, opened twice: the warning once; another endpoint: once more."""
    from glovebox.harness import free_port
    from wire.session import Endpoints, open_session

    first, second = (f"tcp/127.0.0.1:{free_port()}" for _ in range(2))
    for where in (first, first, second):
        with open_session(Endpoints.router(where, secure=False)):
            pass
    err = capsys.readouterr().err
    assert err.count("WARNING: --insecure: the bus is plain tcp") == 2, err
    assert err.count(first) == 1 and err.count(second) == 1, err
