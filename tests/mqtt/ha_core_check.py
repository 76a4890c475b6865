"""By hand, not in the suite: a real Home Assistant core loads the bridge's discovery from a real broker.

Home Assistant 2024.3 is the last release that runs on Python 3.11; it needs its own virtualenv
(its pins clash with ours: paho-mqtt 1.6)::

    python3.11 -m venv /tmp/havenv
    /tmp/havenv/bin/pip install homeassistant==2024.3.3 paho-mqtt==1.6.1 janus==1.0.0
    .venv/bin/python tests/mqtt/ha_core_check.py /tmp/havenv/bin/python

It starts Mosquitto, a Zenoh router, ``eldercare alarm`` and ``eldercare mqtt`` on 127.0.0.1, then
Home Assistant's core (``http`` on 127.0.0.1, the MQTT integration with discovery on) in that
virtualenv; prints every entity Home Assistant made, its state and attributes, presses a room's
Acknowledge button through Home Assistant's own ``button.press`` service, and prints what came back.
"""
from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE.parents[1]))

HA_SIDE = r'''
import asyncio, json, sys, tempfile, time
from pathlib import Path
port, http_port, wait_s = int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3])
d = Path(tempfile.mkdtemp(prefix="ha-"))
(d / "configuration.yaml").write_text("")  # the MQTT integration reads it for YAML-configured entities
(d / ".storage").mkdir()
(d / ".storage" / "core.config_entries").write_text(json.dumps({"version": 1, "minor_version": 1, "key": "core.config_entries",
    "data": {"entries": [{"entry_id": "0123456789abcdef0123456789abcdef", "version": 1, "minor_version": 1, "domain": "mqtt",
    "title": "127.0.0.1", "data": {"broker": "127.0.0.1", "port": port, "username": "ha", "password": "ha-pass", "discovery": True},
    "options": {}, "pref_disable_new_entities": False, "pref_disable_polling": False, "source": "user", "unique_id": None,
    "disabled_by": None}]}}))

async def main():
    from homeassistant import bootstrap, config as conf_util, config_entries, core, loader
    from homeassistant.helpers import device_registry as dr, entity_registry as er
    from homeassistant.setup import async_setup_component
    hass = core.HomeAssistant(str(d))
    loader.async_setup(hass)
    hass.config_entries = config_entries.ConfigEntries(hass, {})
    await bootstrap.async_load_base_functionality(hass)
    await conf_util.async_process_ha_core_config(hass, {"name": "check", "time_zone": "UTC", "latitude": 0, "longitude": 0,
                                                        "elevation": 0, "unit_system": "metric"})
    assert await async_setup_component(hass, "homeassistant", {})
    await hass.config_entries.async_initialize()
    assert await async_setup_component(hass, "http", {"http": {"server_host": "127.0.0.1", "server_port": http_port}})
    assert await async_setup_component(hass, "mqtt", {})
    await hass.async_start()
    await asyncio.sleep(wait_s)
    ents = [e for e in er.async_get(hass).entities.values() if e.platform == "mqtt"]
    out = {"entities": {}, "devices": sorted(x.name for x in dr.async_get(hass).devices.values() if any(i[0] == "mqtt" for i in x.identifiers))}
    for e in ents:
        st = hass.states.get(e.entity_id)
        out["entities"][e.entity_id] = {"unique_id": e.unique_id, "state": st and st.state, "attributes": st and dict(st.attributes)}
    button = next((e.entity_id for e in ents if e.entity_id.startswith("button.")), None)
    if button:
        await hass.services.async_call("button", "press", {"entity_id": button}, blocking=True)
        await asyncio.sleep(2.0)
        out["pressed"] = {"entity": button, "attributes": dict(hass.states.get(button).attributes)}
    print("RESULT " + json.dumps(out, default=str), flush=True)
    await hass.async_stop()

asyncio.run(main())
'''


def main(ha_python: str) -> int:
    import yaml

    from alarm.streams import EXAMPLE, example_dict
    from helpers.procs import eldercare, free_port, stop
    from helpers.secure_router import SecureRouter
    from mqtt.broker import PASSWORD, Mosquitto
    from mqtt.conftest import API_TOKEN, site_data
    from services.common.config import site_from_dict

    tmp = Path(tempfile.mkdtemp(prefix="ha-core-check-"))
    broker = Mosquitto(tmp / "mosquitto").start()
    bus_site = example_dict()
    bus_site["mqtt"] = {"enabled": True}
    router = SecureRouter(site_from_dict(bus_site, str(EXAMPLE), EXAMPLE.parent), tmp / "bus")
    router.start()
    site = tmp / "site.yaml"
    site.write_text(yaml.safe_dump(site_data(router.bus_section(), broker.port, tmp)))
    env = {"ELDERCARE_MQTT_PASSWORD": PASSWORD, "ELDERCARE_API_TOKEN": API_TOKEN, "ELDERCARE_SECRETS_DIR": str(tmp / "none")}
    procs = [eldercare(s, "--site", str(site), env=env, stdout=open(tmp / f"{s}.log", "w")) for s in ("alarm", "mqtt")]
    try:
        time.sleep(6)
        t0 = time.monotonic()
        r = subprocess.run([ha_python, "-c", HA_SIDE, str(broker.port), str(free_port()), "8"], capture_output=True, text=True, timeout=480)
        line = next((x for x in r.stdout.splitlines() if x.startswith("RESULT ")), None)
        if line is None:
            print(r.stdout[-5000:], r.stderr[-5000:], sep="\n")
            return 1
        result = json.loads(line[len("RESULT "):])
        print(f"Home Assistant ran {time.monotonic() - t0:.0f} s; devices: {', '.join(result['devices'])}; {len(result['entities'])} entities")
        for e, v in sorted(result["entities"].items()):
            attrs = {k: a for k, a in (v["attributes"] or {}).items() if k != "friendly_name"}
            print(f"  {e:55s} {v['state']!s:12s} {json.dumps(attrs)[:140]}")
        print("pressed:", json.dumps(result.get("pressed")))
        if not result["entities"]:
            print(r.stderr[-4000:])
        warnings = [x for x in r.stderr.splitlines() if "mqtt" in x.lower() and ("WARNING" in x or "ERROR" in x)]
        print("Home Assistant's MQTT warnings and errors:", *warnings or ["none"], sep="\n  ")
        return 0
    finally:
        for p in procs:
            stop(p)
        router.stop()
        broker.stop()


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else "/tmp/havenv/bin/python"))
