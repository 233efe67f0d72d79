from wire import schema
from wire.session import encoding


def test_encoding_names_the_schema():
    assert str(encoding(schema.Command)) == "application/msgpack;glovebox.Command/2"
