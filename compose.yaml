# hsgnav: one Zenoh router plus one container per service, all from one image.
#   docker compose up --build   # router, sim, mapper, planner (fbe), runner (demo episodes)
# Without a container engine, `hsgnav launch` / `hsgnav demo` run these same commands as
# local processes (see hsgnav/launcher.py); tests parse this file and do exactly that.
name: hsgnav

x-hsgnav-env: &hsgnav-env
  HSGNAV_ROBOT: robot0
  HSGNAV_LOG_LEVEL: INFO
  HSGNAV_ZENOH__MODE: client
  HSGNAV_ZENOH__CONNECT: '["tcp/router:7447"]'

services:
  router:
    # Pinned to the eclipse-zenoh minor version of pyproject.toml (1.10).
    image: eclipse/zenoh:1.10.2
    command: ["--listen", "tcp/0.0.0.0:7447", "--no-multicast-scouting"]
    # The image's zenohd has no local counterpart: run a router session in Python.
    x-local-command: ["hsgnav", "router", "--listen", "tcp/0.0.0.0:7447"]
    ports: ["7447:7447"]

  sim:
    build: .
    image: hsgnav:0.1.0
    command: ["hsgnav", "sim"]
    environment:
      <<: *hsgnav-env
      HSGNAV_SIM__SCENES_DIR: /data/scenes
    volumes: ["./data:/data"]
    depends_on: [router]

  mapper:
    image: hsgnav:0.1.0
    command: ["hsgnav", "mapper"]
    environment:
      <<: *hsgnav-env
      HSGNAV_MAPPER__DETECTOR: noisy
    depends_on: [router, sim]

  planner:
    image: hsgnav:0.1.0
    command: ["hsgnav", "planner"]
    environment:
      <<: *hsgnav-env
      HSGNAV_PLANNER__AGENT: fbe
    depends_on: [router, sim, mapper]

  runner:
    image: hsgnav:0.1.0
    # Generates the demo houses and episodes into /data if missing, then runs them.
    command: ["hsgnav", "run", "--data", "/data", "--prepare-demo", "--agent", "fbe"]
    environment:
      <<: *hsgnav-env
    volumes: ["./data:/data"]
    depends_on: [router, sim, mapper, planner]
