"""Deployment: the docker compose document of a site (``eldercare deploy compose``)."""
