// HttpGet and HttpFetcher (issue 8, core/http_client.h) against nginx on loopback: parallel
// requests within the connection bound over kept-alive connections, the priority order, the
// cancellation of transfers nobody wants, the disk cache, and hostile servers (a slow drip, a
// body over the bound, TLS spoken to a plain server, redirects out of http, 404, 5xx).
#include <doctest/doctest.h>

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <memory>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "core/disk_cache.h"
#include "core/error.h"
#include "core/http_client.h"
#include "tests/nginx_server.h"
#include "tests/test_util.h"

namespace {

namespace fs = std::filesystem;
using softcam::HttpFetcher;

// Slow: 16 KiB/s per connection, so a 16 KiB file takes about a second and transfers overlap.
// Drip: 64 bytes/s. Redirects: out of http, and in a loop.
const std::string kLocations =
    "    location /slow/ { limit_rate 16k; }\n"
    "    location /drip/ { limit_rate 64; }\n"
    "    location /to-file/ { return 302 file:///etc/passwd; }\n"
    "    location /loop/ { return 302 /loop/; }\n"
    "    location /busy/ { return 429; }\n";

std::string Body(const std::string& name, size_t bytes) {
    std::string b(bytes, '\0');
    for (size_t k = 0; k < bytes; ++k) b[k] = char((k * 131 + name.size() * 17 + size_t(name.back())) & 0xff);
    return b;
}

void WriteFile(const std::string& path, const std::string& bytes) {
    fs::create_directories(fs::path(path).parent_path());
    std::ofstream out(path, std::ios::binary);
    out << bytes;
}

HttpFetcher::Request Req(const softcam::test::NginxServer& server, const std::string& path, uint64_t maxBytes = 1 << 20) {
    return {server.Url(path), maxBytes, ""};
}

size_t DistinctConnections(const std::vector<softcam::test::NginxServer::Access>& log) {
    std::set<long> ids;
    for (const auto& a : log) ids.insert(a.connection);
    return ids.size();
}

}  // namespace

TEST_CASE("HttpFetcher: prefetches run in parallel within the connection bound, over kept-alive connections") {
    const std::string dir = softcam::test::FreshDir("fetch-parallel");
    const auto server = softcam::test::StartNginxOrSkip(dir + "/nginx", kLocations);
    if (!server) return;
    std::vector<std::string> names;
    for (int i = 0; i < 12; ++i) {
        names.push_back("slow/t" + std::to_string(i));
        WriteFile(server->Www() + "/" + names.back(), Body(names.back(), 8 << 10));
    }
    HttpFetcher::Options options;
    options.maxConnections = 4;
    HttpFetcher fetcher(options);
    std::vector<HttpFetcher::Request> wanted;
    for (const std::string& n : names) wanted.push_back(Req(*server, n));
    fetcher.Prefetch(wanted);
    for (const std::string& n : names) CHECK(fetcher.Get(Req(*server, n)) == Body(n, 8 << 10));
    const HttpFetcher::Stats s = fetcher.GetStats();
    CHECK(s.peakActive == 4);
    CHECK(s.completed == 12);
    CHECK(s.cancelled == 0);
    const auto log = server->AccessLog(12);
    REQUIRE(log.size() == 12);
    CHECK(std::all_of(log.begin(), log.end(), [](const auto& a) { return a.status == 200; }));
    // Connections kept alive: 12 requests over at most 4 connections.
    CHECK(DistinctConnections(log) <= 4);
}

TEST_CASE("HttpFetcher: a Get goes first, a new list reorders, and transfers nobody wants are cancelled") {
    const std::string dir = softcam::test::FreshDir("fetch-order");
    const auto server = softcam::test::StartNginxOrSkip(dir + "/nginx", kLocations);
    if (!server) return;
    for (const char* n : {"slow/a", "slow/b", "slow/c", "slow/d"}) WriteFile(server->Www() + "/" + n, Body(n, 16 << 10));
    HttpFetcher::Options options;
    options.maxConnections = 1;
    HttpFetcher fetcher(options);
    fetcher.Prefetch({Req(*server, "slow/a"), Req(*server, "slow/b"), Req(*server, "slow/c")});
    // a runs (about a second); the new list drops it and puts c before b.
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    fetcher.Prefetch({Req(*server, "slow/c"), Req(*server, "slow/b")});
    // d is asked for outright: it goes ahead of both.
    CHECK(fetcher.Get(Req(*server, "slow/d")) == Body("slow/d", 16 << 10));
    CHECK(fetcher.Get(Req(*server, "slow/c")) == Body("slow/c", 16 << 10));
    CHECK(fetcher.Get(Req(*server, "slow/b")) == Body("slow/b", 16 << 10));
    CHECK(fetcher.GetStats().cancelled == 1);
    std::vector<std::string> order;
    for (const auto& a : server->AccessLog(4)) order.push_back(a.uri);
    // nginx logs a request when it ends: a's cancelled transfer ends first. c may have started
    // before d's Get arrived and been preempted for it (then it is logged twice): the order of
    // the transfers that delivered is d, c, b.
    REQUIRE(!order.empty());
    CHECK(order.front() == "/slow/a");
    const auto last = [&](const std::string& uri) { return std::find(order.rbegin(), order.rend(), uri) - order.rbegin(); };
    CHECK(last("/slow/d") > last("/slow/c"));
    CHECK(last("/slow/c") > last("/slow/b"));
    // A transfer preempted before its request reached nginx is not in the log.
    CHECK(order.size() >= 4);
    CHECK(order.size() <= 4 + fetcher.GetStats().preempted);
}

TEST_CASE("HttpFetcher: an empty list cancels every transfer at once, and the fetcher goes on") {
    const std::string dir = softcam::test::FreshDir("fetch-cancel");
    const auto server = softcam::test::StartNginxOrSkip(dir + "/nginx", kLocations);
    if (!server) return;
    std::vector<HttpFetcher::Request> wanted;
    for (int i = 0; i < 6; ++i) {
        const std::string n = "slow/big" + std::to_string(i);
        WriteFile(server->Www() + "/" + n, Body(n, 1 << 20));  // about a minute each
        wanted.push_back(Req(*server, n, 2 << 20));
    }
    WriteFile(server->Www() + "/small", "small");
    HttpFetcher fetcher({});
    fetcher.Prefetch(wanted);
    for (int i = 0; i < 100 && fetcher.GetStats().active < 6; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(20));
    CHECK(fetcher.GetStats().active == 6);
    fetcher.Prefetch({});
    for (int i = 0; i < 100 && fetcher.GetStats().active > 0; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(20));
    CHECK(fetcher.GetStats().active == 0);
    CHECK(fetcher.GetStats().cancelled == 6);
    CHECK(fetcher.Get(Req(*server, "small")) == "small");
    // Each cancelled transfer got a small part of its megabyte.
    CHECK(fetcher.GetStats().bytes < 6 * (256u << 10));
}

TEST_CASE("HttpFetcher: with a disk cache, bodies come back without the server") {
    const std::string dir = softcam::test::FreshDir("fetch-disk");
    const auto server = softcam::test::StartNginxOrSkip(dir + "/nginx", kLocations);
    if (!server) return;
    for (const char* n : {"t/1", "t/2", "t/3"}) WriteFile(server->Www() + "/" + n, Body(n, 3000));
    HttpFetcher::Options options;
    options.http.retries = 0;
    {
        options.diskCache = std::make_shared<softcam::DiskCache>(dir + "/cache", 1 << 20);
        HttpFetcher fetcher(options);
        fetcher.Prefetch({Req(*server, "t/1"), Req(*server, "t/2")});
        CHECK(fetcher.Get(Req(*server, "t/1")) == Body("t/1", 3000));
        CHECK(fetcher.Get(Req(*server, "t/2")) == Body("t/2", 3000));
        HttpFetcher::Request keyed = Req(*server, "t/3");
        keyed.cacheKey = keyed.url + "#v1";
        CHECK(fetcher.Get(keyed) == Body("t/3", 3000));
    }
    // Written by the fetcher's thread after the bodies were handed over, at the latest when it stops.
    CHECK(options.diskCache->GetStats().writes == 3);
    const std::string missing = server->Url("t/4");
    const std::string v2 = server->Url("t/3") + "#v2";
    server->Stop();
    options.diskCache = std::make_shared<softcam::DiskCache>(dir + "/cache", 1 << 20);  // a later session
    HttpFetcher fetcher(options);
    fetcher.Prefetch({Req(*server, "t/1"), Req(*server, "t/2")});  // cached: nothing to fetch
    CHECK(fetcher.Get(Req(*server, "t/1")) == Body("t/1", 3000));
    CHECK(fetcher.Get(Req(*server, "t/2")) == Body("t/2", 3000));
    HttpFetcher::Request keyed = Req(*server, "t/3");
    keyed.cacheKey = keyed.url + "#v1";
    CHECK(fetcher.Get(keyed) == Body("t/3", 3000));
    CHECK(fetcher.GetStats().diskHits == 3);
    CHECK(fetcher.GetStats().started == 0);
    // Another version of the same URL is not in the cache: the refused server answers.
    keyed.cacheKey = v2;
    CHECK_THROWS_AS(fetcher.Get(keyed), softcam::TransientIoError);
    CHECK_THROWS_AS(fetcher.Get({missing, 1 << 20, ""}), softcam::TransientIoError);
}

TEST_CASE("HTTP: hostile servers fail cleanly, naming the URL and the cause") {
    const std::string dir = softcam::test::FreshDir("fetch-hostile");
    const auto server = softcam::test::StartNginxOrSkip(dir + "/nginx", kLocations);
    if (!server) return;
    WriteFile(server->Www() + "/drip/tile", Body("drip", 64 << 10));
    WriteFile(server->Www() + "/big", Body("big", 64 << 10));
    softcam::HttpOptions quick;
    quick.lowSpeedBytes = 1024;
    quick.lowSpeedSeconds = 1;
    quick.retries = 0;
    HttpFetcher::Options options;
    options.http = quick;
    HttpFetcher fetcher(options);
    const auto start = std::chrono::steady_clock::now();
    for (int pass = 0; pass < 2; ++pass) {
        INFO((pass == 0 ? "HttpGet" : "HttpFetcher"));
        const auto get = [&](const std::string& path, uint64_t maxBytes) {
            if (pass == 0) return softcam::HttpGet(server->Url(path), maxBytes, quick);
            return fetcher.Get(Req(*server, path, maxBytes));
        };
        // A slow drip: cut off by the low-speed limit, retried later by the tile cache.
        CHECK_THROWS_WITH_AS(get("drip/tile", 1 << 20), doctest::Contains("too slow"), softcam::TransientIoError);
        // A body over the bound: cut off as it arrives.
        CHECK_THROWS_WITH_AS(get("big", 1000), doctest::Contains("response larger than 1000 bytes"), softcam::FormatError);
        CHECK_THROWS_AS(get("nothing", 1000), softcam::HttpNotFound);
        CHECK_THROWS_WITH_AS(get("unavailable/x", 1000), doctest::Contains("HTTP 503"), softcam::TransientIoError);
        CHECK_THROWS_WITH_AS(get("busy/x", 1000), doctest::Contains("HTTP 429"), softcam::TransientIoError);
        // Redirects leave neither http(s) nor a loop.
        CHECK_THROWS_AS(get("to-file/x", 1000), softcam::IoError);
        try {
            get("loop/", 1000);
            FAIL("a redirect loop returned");
        } catch (const softcam::TransientIoError&) {
            FAIL("a redirect loop is not transient");
        } catch (const softcam::IoError& e) {
            CHECK(std::string(e.what()).find("edirect") != std::string::npos);
        }
    }
    // TLS spoken to a plain HTTP server: a TLS failure, not retried.
    const std::string https = "https://127.0.0.1:" + std::to_string(server->Port()) + "/big";
    try {
        softcam::HttpGet(https, 1 << 20, quick);
        FAIL("TLS to a plain server returned");
    } catch (const softcam::TransientIoError& e) {
        FAIL(e.what());
    } catch (const softcam::IoError& e) {
        CHECK(std::string(e.what()).find(https + ": TLS: ") == 0);
    }
    CHECK_THROWS_WITH_AS(fetcher.Get({https, 1 << 20, ""}), doctest::Contains("TLS: "), softcam::IoError);
    // Nothing waited for a timeout: the drips are cut after about a second each.
    CHECK(std::chrono::steady_clock::now() - start < std::chrono::seconds(20));
}

TEST_CASE("HttpFetcher: a Get with every connection busy preempts the least wanted prefetch, and a body being decoded is not fetched again") {
    const std::string dir = softcam::test::FreshDir("fetch-preempt");
    const auto server = softcam::test::StartNginxOrSkip(dir + "/nginx", kLocations);
    if (!server) return;
    for (const char* n : {"slow/p0", "slow/p1", "now"}) WriteFile(server->Www() + "/" + n, Body(n, 16 << 10));
    HttpFetcher::Options options;
    options.maxConnections = 2;
    HttpFetcher fetcher(options);
    fetcher.Prefetch({Req(*server, "slow/p0"), Req(*server, "slow/p1")});
    for (int i = 0; i < 100 && fetcher.GetStats().active < 2; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    REQUIRE(fetcher.GetStats().active == 2);
    CHECK(fetcher.Get(Req(*server, "now")) == Body("now", 16 << 10));
    CHECK(fetcher.GetStats().preempted == 1);
    // The preempted prefetch (p1, the less wanted) is still wanted: it starts again and arrives.
    CHECK(fetcher.Get(Req(*server, "slow/p1")) == Body("slow/p1", 16 << 10));
    CHECK(fetcher.Get(Req(*server, "slow/p0")) == Body("slow/p0", 16 << 10));
    // The cache lists tiles its loaders are decoding: those are not fetched again.
    const size_t requests = server->AccessLog().size();
    fetcher.Prefetch({Req(*server, "slow/p0"), Req(*server, "slow/p1"), Req(*server, "now")});
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    CHECK(fetcher.GetStats().active == 0);
    CHECK(server->AccessLog().size() == requests);
    std::vector<std::string> order;
    for (const auto& a : server->AccessLog()) order.push_back(a.uri);
    // p1's preempted transfer, if it reached nginx, was logged when it was cut.
    CHECK(std::count(order.begin(), order.end(), "/slow/p1") >= 1);
    CHECK(std::count(order.begin(), order.end(), "/now") == 1);
}

TEST_CASE("HTTP: a server whose certificate does not verify fails with a TLS error, not retried") {
    const std::string dir = softcam::test::FreshDir("fetch-tls");
    if (!fs::exists("/usr/bin/openssl")) {
        MESSAGE("openssl is not installed: skipping the certificate test");
        return;
    }
    // A self-signed certificate for 127.0.0.1, and a free port for nginx's TLS listener.
    const softcam::test::ProcessResult cert = softcam::test::RunProcess(
        {"/usr/bin/openssl", "req", "-x509", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes", "-keyout",
         dir + "/key.pem", "-out", dir + "/cert.pem", "-days", "2", "-subj", "/CN=127.0.0.1"},
        60);
    REQUIRE_MESSAGE(cert.exitCode == 0, cert.output);
    int tlsPort = 0;
    for (int p = 30000 + int(getpid() % 20000), tries = 0; tries < 100 && tlsPort == 0; ++p, ++tries) {
        if (!softcam::test::PortAnswers(p)) tlsPort = p;
    }
    const auto server = softcam::test::StartNginxOrSkip(
        dir + "/nginx", "    listen 127.0.0.1:" + std::to_string(tlsPort) + " ssl;\n    ssl_certificate " + dir +
                            "/cert.pem;\n    ssl_certificate_key " + dir + "/key.pem;\n");
    if (!server) return;
    WriteFile(server->Www() + "/tile", "tile");
    const std::string url = "https://127.0.0.1:" + std::to_string(tlsPort) + "/tile";
    const auto start = std::chrono::steady_clock::now();
    try {
        softcam::HttpGet(url, 1 << 20);
        FAIL("a self-signed certificate was accepted");
    } catch (const softcam::TransientIoError& e) {
        FAIL(e.what());
    } catch (const softcam::IoError& e) {
        const std::string message = e.what();
        CHECK(message.find(url + ": TLS: ") == 0);
        CHECK(message.find("certificate") != std::string::npos);
        CHECK(message.find("attempts") == std::string::npos);  // not retried
    }
    HttpFetcher fetcher({});
    CHECK_THROWS_WITH_AS(fetcher.Get({url, 1 << 20, ""}), doctest::Contains("TLS: "), softcam::IoError);
    CHECK(std::chrono::steady_clock::now() - start < std::chrono::seconds(10));
    // The plain listener of the same server answers.
    CHECK(softcam::HttpGet(server->Url("tile"), 1 << 20) == "tile");
}
