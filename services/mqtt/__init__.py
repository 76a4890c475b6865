"""The MQTT bridge: eldercare as devices in Home Assistant (docs/HOME_ASSISTANT.md).

- :mod:`.topics`: every topic the bridge uses, and the ids Home Assistant knows the entities by;
- :mod:`.discovery`: the retained discovery config of each entity (one device per room, one for the site);
- :mod:`.home`: the pure core: bus facts in, the payload of every state topic out (no positions unless asked);
- :mod:`.broker`: the paho-mqtt client: login, TLS, last will, reconnecting by itself;
- :mod:`.service`: the shell (``eldercare mqtt``): bus subscriptions, the sync and acknowledge workers, REST health.
"""
