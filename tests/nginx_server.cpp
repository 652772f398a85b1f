#include "tests/nginx_server.h"

#include <doctest/doctest.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "tests/test_util.h"

namespace softcam::test {

namespace fs = std::filesystem;

bool PortAnswers(int port) {
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    if (fd < 0) return false;
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(uint16_t(port));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    const bool ok = ::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0;
    ::close(fd);
    return ok;
}

NginxServer::NginxServer(const std::string& exe, const std::string& dir, const std::string& extraConfig)
    : exe_(exe), dir_(dir), extra_(extraConfig) {
    fs::create_directories(dir + "/www");
    for (int port = 20000 + int(getpid() % 20000), tries = 0; tries < 40 && port_ == 0; ++port, ++tries) {
        if (PortAnswers(port)) continue;
        WriteConfig(port);
        Spawn(port);
    }
}

NginxServer::~NginxServer() { Stop(); }

std::string NginxServer::Url(const std::string& path) const {
    return "http://127.0.0.1:" + std::to_string(port_) + "/" + path;
}

void NginxServer::Stop() {
    if (pid_ > 0) {
        kill(pid_, SIGTERM);
        waitpid(pid_, nullptr, 0);
        pid_ = 0;
    }
}

bool NginxServer::Restart() {
    Stop();
    const int port = port_;
    port_ = 0;
    for (int i = 0; i < 50 && port_ == 0; ++i) {
        Spawn(port);
        if (port_ == 0) std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    return port_ != 0;
}

namespace {

std::vector<NginxServer::Access> ReadAccessLog(const std::string& path) {
    std::vector<NginxServer::Access> log;
    std::ifstream in(path);
    std::string line;
    while (std::getline(in, line)) {
        std::istringstream fields(line);
        NginxServer::Access a;
        if (fields >> a.connection >> a.status >> a.uri) log.push_back(a);
    }
    return log;
}

}  // namespace

std::vector<NginxServer::Access> NginxServer::AccessLog(size_t atLeast) const {
    using Clock = std::chrono::steady_clock;
    const auto deadline = Clock::now() + std::chrono::seconds(10);
    const auto quiet = std::chrono::milliseconds(250);
    std::vector<Access> log = ReadAccessLog(dir_ + "/access.log");
    auto grew = Clock::now();
    while (Clock::now() < deadline && (log.size() < atLeast || Clock::now() - grew < quiet)) {
        std::this_thread::sleep_for(std::chrono::milliseconds(25));
        std::vector<Access> now = ReadAccessLog(dir_ + "/access.log");
        if (now.size() != log.size()) grew = Clock::now();
        log = std::move(now);
    }
    return log;
}

// Starts nginx on `port` (the configuration written for it); sets pid_ and port_ when it answers.
void NginxServer::Spawn(int port) {
    pid_t pid = pid_t(SpawnBackground({exe_, "-c", dir_ + "/nginx.conf", "-p", dir_}));
    if (pid == 0) return;
    for (int i = 0; i < 100; ++i) {
        int status = 0;
        if (waitpid(pid, &status, WNOHANG) == pid) {
            pid = 0;  // lost the port: try the next
            break;
        }
        if (PortAnswers(port)) {
            pid_ = pid;
            port_ = port;
            return;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    if (pid > 0) {
        kill(pid, SIGKILL);
        waitpid(pid, nullptr, 0);
    }
}

void NginxServer::WriteConfig(int port) const {
    std::ofstream c(dir_ + "/nginx.conf");
    c << "daemon off;\nmaster_process off;\nworker_processes 1;\npid " << dir_ << "/nginx.pid;\n"
      << "error_log " << dir_ << "/error.log;\nevents { worker_connections 256; }\nhttp {\n"
      << "  log_format softcam '$connection $status $request_uri';\n"
      << "  access_log " << dir_ << "/access.log softcam;\n";
    for (const char* t : {"client_body", "proxy", "fastcgi", "uwsgi", "scgi"}) {
        c << "  " << t << "_temp_path " << dir_ << "/" << t << ";\n";
    }
    c << "  server {\n    listen 127.0.0.1:" << port << ";\n    root " << dir_ << "/www;\n"
      << "    location /unavailable/ { return 503; }\n"
      << extra_ << "\n  }\n}\n";
}

std::unique_ptr<NginxServer> StartNginxOrSkip(const std::string& dir, const std::string& extraConfig) {
    const std::string exe = fs::exists("/usr/sbin/nginx") ? "/usr/sbin/nginx" : "";
    if (exe.empty()) {
        MESSAGE("nginx is not installed: skipping the HTTP tests (scripts/install-deps.sh --ci installs nginx-light)");
        return nullptr;
    }
    auto server = std::make_unique<NginxServer>(exe, dir, extraConfig);
    REQUIRE_MESSAGE(server->Port() > 0, "could not start nginx");
    return server;
}

}  // namespace softcam::test
