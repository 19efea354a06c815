# Dismantle server image: Debian 12 packages, Release build, `dismantle` as the entry point.
#   docker build -t dismantle .
#   docker run --rm -p 8080:8080 -v dismantle-data:/data dismantle   # the server, examples loaded
#   docker run --rm -v "$PWD:/work" dismantle check /work/scene.json --json
FROM debian:12

WORKDIR /src
COPY scripts/install-deps.sh /src/scripts/install-deps.sh
# Dependencies first, in their own layer, so that source edits do not reinstall packages.
RUN DISMANTLE_WITH_NODE=1 scripts/install-deps.sh && rm -rf /var/lib/apt/lists/*

COPY . /src
# A host build tree copied along would carry a CMakeCache.txt for another source path. The
# viewer's three and cytoscape come from package-lock.json (served from /src/node_modules).
RUN rm -rf /src/build /src/build-* /src/node_modules \
    && cd /src && npm ci --omit=dev --no-audit --no-fund \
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
