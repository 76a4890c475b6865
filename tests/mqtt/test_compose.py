"""The generated compose file has the bridge when the site enables it, and only then."""
import pytest

from deploy.spec import compose_of, example_data, problems
from services.deploy.compose import ComposeError


def with_mqtt(**mqtt) -> dict:
    data = example_data()
    data["mqtt"] = {"enabled": True, "host": "homeassistant.local", "username": "eldercare", **mqtt}
    return data


def test_the_bridge_is_in_the_compose_file_only_when_enabled():
    assert "mqtt" not in compose_of(example_data())["services"]
    data = example_data()
    data["mqtt"] = {"enabled": False, "host": "homeassistant.local"}
    assert "mqtt" not in compose_of(data)["services"]
    doc = compose_of(with_mqtt())
    svc = doc["services"]["mqtt"]
    assert svc["command"] == ["mqtt", "--site", "/config/site.yaml", "--host", "0.0.0.0", "--port", "8500"]
    assert svc["env_file"] == ["./deploy/secrets.env"]
    assert svc["depends_on"] == {"zenoh": {"condition": "service_started"}}
    assert "ports" not in svc and not any(v.endswith(":/data") for v in svc["volumes"])  # health only; no database
    assert "8500" in svc["healthcheck"]["test"][-1]
    assert "mqtt-data" not in doc.get("volumes", {})
    assert problems(doc) == []


def test_with_docker_secrets_the_bridge_gets_the_broker_password_and_the_api_token():
    doc = compose_of(with_mqtt(), secrets="files")
    assert doc["services"]["mqtt"]["secrets"] == ["api_token", "mqtt_password", {"source": "bus-mqtt", "target": "bus_password"}]
    assert doc["secrets"]["mqtt_password"] == {"file": "./deploy/secrets/mqtt_password"}
    assert doc["secrets"]["bus-mqtt"] == {"file": "./deploy/bus/main/passwords/mqtt"}  # its own bus user, as every service
    assert doc["services"]["mqtt"]["environment"]["ELDERCARE_BUS_USER"] == "mqtt"
    assert "api_token" in doc["secrets"] and "twilio_auth_token" in doc["secrets"]
    assert problems(doc) == []


def test_a_box_without_the_site_services_has_no_bridge_and_a_port_clash_is_refused():
    assert "mqtt" not in compose_of(with_mqtt(), rooms=("bedroom",), site_services=False)["services"]
    data = with_mqtt()
    data["services"]["mqtt"] = {"host": "0.0.0.0", "port": 8300}
    with pytest.raises(ComposeError) as err:
        compose_of(data)
    assert err.value.problems == ["services: mqtt and alarm would both listen on port 8300; set services.mqtt.port to a free one"]
