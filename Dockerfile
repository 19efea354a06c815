# Dismantle server image: Debian 12 packages, Release build, `dismantle` as the entry point.
#   docker build -t dismantle .
#   docker run --rm dismantle                                  # checks the example tower
#   docker run --rm -v "$PWD:/data" dismantle check /data/scene.json --json
FROM debian:12

WORKDIR /src
COPY scripts/install-deps.sh /src/scripts/install-deps.sh
# Dependencies first, in their own layer, so that source edits do not reinstall packages.
RUN scripts/install-deps.sh && rm -rf /var/lib/apt/lists/*

COPY . /src
# A host build tree copied along would carry a CMakeCache.txt for another source path.
RUN rm -rf /src/build /src/build-* \
    && cmake -S /src -B /src/build -G Ninja -DCMAKE_BUILD_TYPE=Release \
       -DDISMANTLE_BUILD_TESTS=OFF -DDISMANTLE_BUILD_BENCH=OFF \
    && cmake --build /src/build -j2 --target dismantle

ENTRYPOINT ["/src/build/dismantle"]
CMD ["check", "/src/examples/tower.json"]
