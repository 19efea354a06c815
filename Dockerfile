# Dismantle server image: Debian 12 packages, Release build, `dismantle` as the entry point.
#   docker build -t dismantle .
#   docker run -d --name dismantle -p 127.0.0.1:8080:8080 -v dismantle-data:/data dismantle   # the server, examples loaded
#   docker run --rm -v "$PWD:/work" dismantle check /work/scene.json --json
# Tokens: inside the container the server listens on 0.0.0.0 (it must, for a published port to
# reach it), and a server bound beyond loopback refuses to start without API tokens. So CMD
# passes --auth-token-file /data/tokens: the first start creates it in the volume (mode 0600,
# hashes only) with a write token "admin" and prints that token once on stderr:
#   docker logs dismantle 2>&1 | grep -A1 'created /data/tokens'
#   docker exec dismantle /src/build/dismantle token create --file /data/tokens --name NAME --scope read
#   docker restart dismantle   # tokens are read at start
# Several machines (README, "Deploying on several machines"): the same image runs API servers
# and workers on one PostgreSQL, e.g.
#   docker run -d -p 127.0.0.1:8080:8080 -v dismantle-data:/data dismantle serve --host 0.0.0.0 \
#     --port 8080 --db postgresql://dismantle@db/dismantle --workers 0 --auth-token-file /data/tokens
#   docker run -d dismantle worker --db postgresql://dismantle@db/dismantle --threads 8
# (podman takes the same commands.) A command given after the image replaces CMD: a `serve` there
# must pass --auth-token-file itself. The server speaks plain HTTP, so tokens cross the network in
# clear: publish it on the host's loopback (127.0.0.1:8080:8080, as above) unless a TLS proxy is
# in front.
FROM debian:12

WORKDIR /src
COPY scripts/install-deps.sh /src/scripts/install-deps.sh
# Dependencies first, in their own layer, so that source edits do not reinstall packages.
# The image is a client of PostgreSQL (libpq), never its server: DISMANTLE_WITHOUT_PG_SERVER=1.
RUN DISMANTLE_WITH_NODE=1 DISMANTLE_WITHOUT_PG_SERVER=1 scripts/install-deps.sh \
    && rm -rf /var/lib/apt/lists/*

# .dockerignore keeps build trees, node_modules and databases out of the context. The viewer's
# three and cytoscape come from package-lock.json (served from /src/node_modules).
COPY . /src
RUN cd /src && npm ci --omit=dev --no-audit --no-fund \
    && cmake -S /src -B /src/build -G Ninja -DCMAKE_BUILD_TYPE=Release \
       -DDISMANTLE_BUILD_TESTS=OFF -DDISMANTLE_BUILD_BENCH=OFF \
    && cmake --build /src/build -j2 --target dismantle

# The asap_beam examples name meshes in ../shared/data, which is not in the image, so they are
# not loaded here.
VOLUME /data
EXPOSE 8080
ENTRYPOINT ["/src/build/dismantle"]
CMD ["serve", "--host", "0.0.0.0", "--port", "8080", "--db", "/data/dismantle.db", \
     "--auth-token-file", "/data/tokens", \
     "--load", "/src/examples/experiment1.json", "/src/examples/experiment2.json", \
     "/src/examples/experiment3.json", "/src/examples/experiment4.json", \
     "/src/examples/overhang.json", "/src/examples/six_stacks.json", "/src/examples/tower.json"]
