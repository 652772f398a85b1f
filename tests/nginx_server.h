// nginx (Debian nginx-light) on loopback for the HTTP tests (issue 8): in the foreground (daemon
// off, no master), everything under its own folder, serving dir/www, with an access log that
// names each request's connection so tests can count connections and see the request order.
#pragma once

#include <sys/types.h>

#include <memory>
#include <string>
#include <vector>

namespace softcam::test {

class NginxServer {
public:
    /// `extraConfig` goes inside the server block (locations with limit_rate, return codes...).
    /// Always there: `location /unavailable/ { return 503; }`.
    NginxServer(const std::string& exe, const std::string& dir, const std::string& extraConfig = "");
    ~NginxServer();
    NginxServer(const NginxServer&) = delete;
    NginxServer& operator=(const NginxServer&) = delete;

    int Port() const { return port_; }
    std::string Www() const { return dir_ + "/www"; }
    std::string Url(const std::string& path) const;
    /// Stops the server: the port then refuses connections.
    void Stop();
    /// Starts it again on the same port.
    bool Restart();

    /// One access-log line: the connection serial number, the status and the URI requested.
    struct Access {
        long connection = 0;
        int status = 0;
        std::string uri;
    };
    /// The log once it has settled: nginx writes a request's line when it finalises the request,
    /// which can be a moment after the client has read the whole body, so this waits (at most 10
    /// s) until the log holds at least `atLeast` lines and has not grown for 250 ms.
    std::vector<Access> AccessLog(size_t atLeast = 0) const;

private:
    void Spawn(int port);
    void WriteConfig(int port) const;

    std::string exe_, dir_, extra_;
    pid_t pid_ = 0;
    int port_ = 0;
};

/// True when something accepts connections on 127.0.0.1:port.
bool PortAnswers(int port);

/// nginx under `dir`, or nullptr (with a doctest MESSAGE) when nginx is not installed. REQUIREs
/// that it started.
std::unique_ptr<NginxServer> StartNginxOrSkip(const std::string& dir, const std::string& extraConfig = "");

}  // namespace softcam::test
