// Pyramids over HTTP (issue 8), against a real static server: nginx (Debian nginx-light) on
// loopback with a generated configuration, serving pyramids the test builds. A render over HTTP
// equals the render of the same local files bit for bit; a missing tile falls back to coarser
// data; hostile responses (too large, garbage, 5xx) and a refused connection fail cleanly.
#include <doctest/doctest.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "core/dzi.h"
#include "core/tile_cache.h"
#include "tests/nginx_server.h"
#include "tests/test_util.h"


namespace {

namespace fs = std::filesystem;

using softcam::test::NginxServer;
using softcam::test::StartNginxOrSkip;

const std::vector<std::string> kView = {"--size", "320x180", "--view", "lens=perspective,fov=50,yaw=30,pitch=10", "-q"};

softcam::test::ProcessResult Render(const std::string& input, const std::string& output) {
    std::vector<std::string> args = {"render", input, "-o", output};
    args.insert(args.end(), kView.begin(), kView.end());
    return softcam::test::RunSoftcam(args, 120);
}

}  // namespace

TEST_CASE("HTTP: a render over HTTP equals the render of the same local pyramid bit for bit") {
    const std::string dir = softcam::test::FreshDir("http-render");
    const std::unique_ptr<NginxServer> server = StartNginxOrSkip(dir + "/nginx");
    if (!server) return;
    const std::string input = softcam::test::SharedData("hdri/forest.exr");
    for (const char* format : {"jpeg", "exr"}) {
        const std::string where = format;
        INFO(where);
        const std::string name = std::string("pano-") + format;
        REQUIRE(softcam::test::RunSoftcam({"build", input, "-o", server->Www() + "/" + name + ".dzi", "--dzi-format", format, "-q"})
                    .exitCode == 0);
        const softcam::test::ProcessResult local = Render(server->Www() + "/" + name + ".dzi", dir + "/local.exr");
        const softcam::test::ProcessResult remote = Render(server->Url(name + ".dzi"), dir + "/remote.exr");
        REQUIRE_MESSAGE(local.exitCode == 0, local.output);
        REQUIRE_MESSAGE(remote.exitCode == 0, remote.output);
        CHECK(softcam::test::FileBytes(dir + "/local.exr") == softcam::test::FileBytes(dir + "/remote.exr"));
        const softcam::test::ProcessResult info = softcam::test::RunSoftcam({"info", server->Url(name + ".dzi")});
        CHECK(info.exitCode == 0);
        CHECK(info.output.find("spherical") != std::string::npos);  // the sidecar came over HTTP too
    }
}

TEST_CASE("HTTP: a missing tile falls back to coarser data, hostile tiles fail cleanly, naming the URL") {
    const std::string dir = softcam::test::FreshDir("http-faults");
    const std::unique_ptr<NginxServer> server = StartNginxOrSkip(dir + "/nginx");
    if (!server) return;
    REQUIRE(softcam::test::RunSoftcam({"build", softcam::test::SharedData("hdri/forest.exr"), "-o", server->Www() + "/p.dzi", "-q"})
                .exitCode == 0);
    int top = 0;
    while (fs::exists(server->Www() + "/p_files/" + std::to_string(top + 1))) ++top;
    const std::string level = server->Www() + "/p_files/" + std::to_string(top) + "/";
    std::vector<std::string> tiles;
    for (const auto& e : fs::directory_iterator(level)) tiles.push_back(e.path().filename().string());
    std::sort(tiles.begin(), tiles.end());
    REQUIRE(tiles.size() >= 4);
    fs::remove(level + tiles[0]);  // 404
    {
        std::ofstream garbage(level + tiles[1], std::ios::binary);  // not a JPEG
        garbage << "this is not a jpeg";
    }
    {
        std::ofstream huge(level + tiles[2], std::ios::binary);  // far beyond any tile's size
        const std::string block(1 << 20, 'x');
        for (int i = 0; i < 8; ++i) huge << block;
    }
    // The whole panorama at its own size: every tile of the finest level is sampled.
    std::vector<std::string> args = {"render", server->Url("p.dzi"), "-o", dir + "/out.png", "--size", "2048x1024",
                                     "--view", "lens=spherical,fov=360"};
    const softcam::test::ProcessResult r = softcam::test::RunSoftcam(args, 120);
    CHECK_MESSAGE(r.exitCode == 0, r.output);
    CHECK(r.output.find("HTTP 404") != std::string::npos);
    CHECK(r.output.find(server->Url("p_files/" + std::to_string(top) + "/" + tiles[0])) != std::string::npos);
    CHECK(r.output.find("response larger than") != std::string::npos);
    CHECK(r.output.find("renders from coarser data") != std::string::npos);
    CHECK(r.output.find("/tmp/softcam-http-") == std::string::npos);  // errors name URLs, not private copies
}

TEST_CASE("HTTP: a refused connection, a 5xx and a missing manifest exit 1 with the cause, without hanging") {
    const std::string dir = softcam::test::FreshDir("http-refused");
    const std::unique_ptr<NginxServer> server = StartNginxOrSkip(dir + "/nginx");
    if (!server) return;
    const auto start = std::chrono::steady_clock::now();
    const softcam::test::ProcessResult missing = softcam::test::RunSoftcam({"info", server->Url("nothing.dzi")}, 60);
    CHECK(missing.exitCode == 1);
    CHECK(missing.output.find("HTTP 404") != std::string::npos);
    const softcam::test::ProcessResult unavailable = softcam::test::RunSoftcam({"info", server->Url("unavailable/p.dzi")}, 60);
    CHECK(unavailable.exitCode == 1);
    CHECK(unavailable.output.find("HTTP 503") != std::string::npos);
    CHECK(unavailable.output.find("after 3 attempts") != std::string::npos);
    // A port nothing listens on (nginx's own, after it stopped).
    const std::string closed = server->Url("p.dzi");
    server->Stop();
    const softcam::test::ProcessResult refused = softcam::test::RunSoftcam({"info", closed}, 60);
    CHECK(refused.exitCode == 1);
    CHECK(refused.output.find(closed) != std::string::npos);
    CHECK(std::chrono::steady_clock::now() - start < std::chrono::seconds(30));
    // A URL that does not name a .dzi is a usage error.
    CHECK(softcam::test::RunSoftcam({"info", "http://127.0.0.1:1/folder/"}).exitCode != 0);
}

TEST_CASE("HTTP: tiles that fail while the server is down load once it is back") {
    const std::string dir = softcam::test::FreshDir("http-recover");
    const std::unique_ptr<NginxServer> server = StartNginxOrSkip(dir + "/nginx");
    if (!server) return;
    REQUIRE(softcam::test::RunSoftcam({"build", softcam::test::SharedData("hdri/forest.exr"), "-o", server->Www() + "/p.dzi", "-q"})
                .exitCode == 0);
    auto source = std::shared_ptr<const softcam::TileSource>(softcam::OpenDzi(server->Url("p.dzi")));
    softcam::TileCache cache(source, {uint64_t{64} << 20, 2});
    const softcam::TileKey key{0, 1, 1};
    REQUIRE(cache.LoadNow({softcam::TileKey{0, 0, 0}})[0] != nullptr);  // up: loads
    // The HUD's line about the requests (a local pyramid has none).
    CHECK(source->StatusLine().find("http 0 active  1 fetched") == 0);
    CHECK(softcam::OpenDzi(server->Www() + "/p.dzi")->StatusLine().empty());
    server->Stop();
    CHECK(cache.LoadNow({key})[0] == nullptr);  // down: refused (after the client's own retries)
    CHECK(cache.HasFailed(key));
    CHECK(cache.IsRetrying(key));
    CHECK_FALSE(cache.IsRetrying(softcam::TileKey{0, 0, 0}));
    CHECK(cache.Stats().transientFailures == 1);
    REQUIRE(server->Restart());
    std::this_thread::sleep_for(std::chrono::milliseconds(1100));  // the cache's first retry wait
    cache.Request({key});
    cache.WaitIdle();
    CHECK(cache.Find(key) != nullptr);
    CHECK_FALSE(cache.HasFailed(key));
    CHECK_FALSE(cache.IsRetrying(key));
    CHECK(cache.Stats().failures == 0);
}

TEST_CASE("HTTP: with --http-cache a second session fetches no tile again and renders the same bits, and the cache keeps its limit") {
    const std::string dir = softcam::test::FreshDir("http-disk-cache");
    const std::unique_ptr<NginxServer> server = StartNginxOrSkip(dir + "/nginx");
    if (!server) return;
    REQUIRE(softcam::test::RunSoftcam({"build", softcam::test::SharedData("hdri/forest.exr"), "-o", server->Www() + "/p.dzi", "-q"})
                .exitCode == 0);
    const std::string cache = dir + "/tiles";
    const auto render = [&](const std::string& output, const std::string& mb) {
        std::vector<std::string> args = {"render", server->Url("p.dzi"), "-o", output, "--http-cache", cache, "--http-cache-mb", mb,
                                         "--http-connections", "3"};
        args.insert(args.end(), kView.begin(), kView.end());
        return softcam::test::RunSoftcam(args, 120);
    };
    const softcam::test::ProcessResult first = render(dir + "/first.exr", "64");
    REQUIRE_MESSAGE(first.exitCode == 0, first.output);
    const size_t requests = server->AccessLog().size();
    size_t entries = 0;
    for (const auto& e : fs::directory_iterator(cache)) entries += e.path().extension() == ".softcam-cache";
    CHECK(entries > 0);
    CHECK(entries + 2 == requests);  // every tile fetched was kept (not the manifest and the sidecar)
    // The manifest still comes from the server: it says which version of the tiles is current.
    const softcam::test::ProcessResult second = render(dir + "/second.exr", "64");
    REQUIRE_MESSAGE(second.exitCode == 0, second.output);
    CHECK(server->AccessLog().size() == requests + 2);  // the manifest and the sidecar
    CHECK(softcam::test::FileBytes(dir + "/first.exr") == softcam::test::FileBytes(dir + "/second.exr"));
    // A rebuilt pyramid (another sidecar) at the same URL does not read the old tiles.
    {
        std::ofstream sidecar(server->Www() + "/p.softcam.json", std::ios::app);
        sidecar << " ";
    }
    const softcam::test::ProcessResult rebuilt = render(dir + "/third.exr", "64");
    REQUIRE_MESSAGE(rebuilt.exitCode == 0, rebuilt.output);
    CHECK(server->AccessLog().size() == 2 * requests + 2);  // the tiles again
    CHECK(softcam::test::FileBytes(dir + "/first.exr") == softcam::test::FileBytes(dir + "/third.exr"));
    // An old 2 MiB entry of an earlier session, over a 1 MiB limit: the next session trims the
    // folder to the limit, oldest first.
    const std::string old = cache + "/0123456789abcdef.softcam-cache";
    {
        std::ofstream big(old, std::ios::binary);
        big << std::string(2 << 20, 'x');
    }
    fs::last_write_time(old, fs::file_time_type::clock::now() - std::chrono::hours(24));
    CHECK(render(dir + "/fourth.exr", "1").exitCode == 0);
    CHECK_FALSE(fs::exists(old));
    uint64_t bytes = 0;
    for (const auto& e : fs::directory_iterator(cache)) bytes += e.file_size();
    CHECK(bytes <= (1u << 20));
    // A folder that cannot be a cache is a clear error, and leaves no private folder behind
    // (the fetched tiles' folder is made before the cache is opened; one was left per run).
    const std::string notFolder = server->Www() + "/p.dzi";
    const std::string temporary = dir + "/tmp";
    fs::create_directories(temporary);
    const softcam::test::ProcessResult bad = softcam::test::RunProcess(
        {SOFTCAM_EXE, "render", server->Url("p.dzi"), "-o", dir + "/bad.png", "--http-cache", notFolder, "-q"}, 120, 0,
        {"TMPDIR=" + temporary});
    CHECK(bad.exitCode == 1);
    CHECK(bad.output.find("not a folder") != std::string::npos);
    CHECK(fs::is_empty(temporary));
}
