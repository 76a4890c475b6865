import pytest
import yaml

from alarm.streams import EXAMPLE, example_dict
from helpers.procs import free_port
from services.common.config import site_from_dict

from .broker import MISSING, PASSWORD, USER, Listener, Mosquitto

API_TOKEN = "mqtt-test-api-token-0123456789abcdef0123"  # the alarm service's bearer token (32+ characters)


@pytest.fixture
def mosquitto(tmp_path):
    """A real Mosquitto on 127.0.0.1 (a free port, a password file), stopped afterwards."""
    if MISSING:
        pytest.skip(MISSING)
    broker = Mosquitto(tmp_path / "mosquitto").start()
    yield broker
    broker.stop()


@pytest.fixture
def ha(mosquitto):
    """What Home Assistant would see: a client subscribed to every topic of the broker."""
    client = Listener(mosquitto.port)
    yield client
    client.close()


@pytest.fixture
def secrets_env(monkeypatch, tmp_path):
    """The broker password and the alarm service's token as the services read them; no secrets directory."""
    monkeypatch.setenv("ELDERCARE_SECRETS_DIR", str(tmp_path / "no-secrets"))
    monkeypatch.setenv("ELDERCARE_MQTT_PASSWORD", PASSWORD)
    monkeypatch.setenv("ELDERCARE_API_TOKEN", API_TOKEN)
    return monkeypatch


@pytest.fixture
def bus_site():
    """The example site with its MQTT bridge on: the test router then has the bridge's bus user."""
    data = example_dict()
    data["mqtt"] = {"enabled": True}
    return site_from_dict(data, "the example site with MQTT", EXAMPLE.parent)


def site_data(bus: dict, broker_port: int, tmp_path, **mqtt) -> dict:
    """The example site on the test router (its ``bus`` section) and broker, with free HTTP ports and data in tmp_path."""
    data = example_dict()
    data["bus"] = bus
    data["storage"] = {"data_dir": str(tmp_path / "data")}
    alarm_port = free_port()
    data["services"] = {"alarm": {"host": "127.0.0.1", "port": alarm_port}, "mqtt": {"host": "127.0.0.1", "port": free_port()}}
    data["notify"]["alarm_api_url"] = f"http://127.0.0.1:{alarm_port}"
    data["mqtt"] = {"enabled": True, "host": "127.0.0.1", "port": broker_port, "username": USER, **mqtt}
    return data


@pytest.fixture
def write_site(tmp_path, router, mosquitto):
    def write(**mqtt):
        path = tmp_path / "site.yaml"
        path.write_text(yaml.safe_dump(site_data(router.bus_section(), mosquitto.port, tmp_path, **mqtt)))
        return path
    return write
