# Dismantle server image: Debian 12 packages, Release build, `dismantle` as the entry point.
#   docker build -t dismantle .
#   docker run --rm -p 127.0.0.1:8080:8080 -v dismantle-data:/data dismantle   # the server, examples loaded
#   docker run --rm -v "$PWD:/work" dismantle check /work/scene.json --json
# Exposure: the API has no authentication yet. Inside the container the server listens on
# 0.0.0.0 (it must, for a published port to reach it); publish it on the host's loopback only
# (127.0.0.1:8080:8080, as above). `-p 8080:8080` or `-P` would open it to every network the
# host is on: anyone who reaches it can store scenes, run plans and delete everything.
FROM debian:12

WORKDIR /src
COPY scripts/install-deps.sh /src/scripts/install-deps.sh
# Dependencies first, in their own layer, so that source edits do not reinstall packages.
RUN DISMANTLE_WITH_NODE=1 scripts/install-deps.sh && rm -rf /var/lib/apt/lists/*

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
     "--load", "/src/examples/experiment1.json", "/src/examples/experiment2.json", \
     "/src/examples/experiment3.json", "/src/examples/experiment4.json", \
     "/src/examples/overhang.json", "/src/examples/six_stacks.json", "/src/examples/tower.json"]
