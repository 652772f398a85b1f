#include "core/http_client.h"

#include <curl/curl.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <memory>
#include <mutex>
#include <thread>

namespace softcam {

namespace {

void GlobalInit() {
    static std::once_flag once;
    std::call_once(once, [] { curl_global_init(CURL_GLOBAL_DEFAULT); });
}

struct EasyDeleter {
    void operator()(CURL* c) const { curl_easy_cleanup(c); }
};

// The calling thread's handle: its connection cache keeps connections alive between requests.
CURL* ThreadHandle() {
    thread_local std::unique_ptr<CURL, EasyDeleter> handle;
    if (!handle) {
        GlobalInit();
        handle.reset(curl_easy_init());
        if (!handle) throw IoError("HTTP: cannot create a libcurl handle");
    }
    curl_easy_reset(handle.get());
    return handle.get();
}

struct Sink {
    std::string body;
    uint64_t maxBytes = 0;
    bool overflow = false;
};

size_t Write(char* data, size_t size, size_t count, void* user) {
    Sink& sink = *static_cast<Sink*>(user);
    const size_t n = size * count;
    if (sink.body.size() + n > sink.maxBytes) {
        sink.overflow = true;
        return 0;  // aborts the transfer: CURLE_WRITE_ERROR
    }
    sink.body.append(data, n);
    return n;
}

}  // namespace

bool IsHttpUrl(const std::string& text) {
    std::string head = text.substr(0, 8);
    std::transform(head.begin(), head.end(), head.begin(), [](unsigned char c) { return char(std::tolower(c)); });
    return head.rfind("http://", 0) == 0 || head.rfind("https://", 0) == 0;
}

std::string HttpGet(const std::string& url, uint64_t maxBytes, const HttpOptions& options) {
    if (!IsHttpUrl(url)) throw UsageError(url + ": not an http or https URL");
    double backoff = options.backoffSeconds;
    for (int attempt = 0;; ++attempt) {
        CURL* curl = ThreadHandle();
        Sink sink;
        sink.maxBytes = maxBytes;
        char error[CURL_ERROR_SIZE] = {};
        curl_easy_setopt(curl, CURLOPT_URL, url.c_str());
        curl_easy_setopt(curl, CURLOPT_PROTOCOLS_STR, "http,https");
        curl_easy_setopt(curl, CURLOPT_REDIR_PROTOCOLS_STR, "http,https");
        curl_easy_setopt(curl, CURLOPT_FOLLOWLOCATION, 1L);
        curl_easy_setopt(curl, CURLOPT_MAXREDIRS, 5L);
        curl_easy_setopt(curl, CURLOPT_NOSIGNAL, 1L);
        curl_easy_setopt(curl, CURLOPT_CONNECTTIMEOUT_MS, long(options.connectTimeoutSeconds * 1000));
        curl_easy_setopt(curl, CURLOPT_TIMEOUT_MS, long(options.totalTimeoutSeconds * 1000));
        curl_easy_setopt(curl, CURLOPT_LOW_SPEED_LIMIT, options.lowSpeedBytes);
        curl_easy_setopt(curl, CURLOPT_LOW_SPEED_TIME, options.lowSpeedSeconds);
        curl_easy_setopt(curl, CURLOPT_MAXFILESIZE_LARGE, curl_off_t(maxBytes));
        curl_easy_setopt(curl, CURLOPT_WRITEFUNCTION, Write);
        curl_easy_setopt(curl, CURLOPT_WRITEDATA, &sink);
        curl_easy_setopt(curl, CURLOPT_ERRORBUFFER, error);
        curl_easy_setopt(curl, CURLOPT_USERAGENT, "softcam");
        const CURLcode rc = curl_easy_perform(curl);
        long status = 0;
        curl_easy_getinfo(curl, CURLINFO_RESPONSE_CODE, &status);
        if (sink.overflow || rc == CURLE_FILESIZE_EXCEEDED) {
            throw FormatError(url + ": response larger than " + std::to_string(maxBytes) + " bytes, rejected");
        }
        std::string cause;
        bool retryable = false;
        if (rc != CURLE_OK) {
            cause = error[0] ? error : curl_easy_strerror(rc);
            const bool tls = rc == CURLE_SSL_CONNECT_ERROR || rc == CURLE_PEER_FAILED_VERIFICATION ||
                             rc == CURLE_SSL_CERTPROBLEM || rc == CURLE_SSL_CACERT_BADFILE;
            if (tls) cause = "TLS: " + cause;
            // Refused, reset, timed out, DNS: may pass. TLS, a protocol or redirect loop: will not.
            retryable = !tls && rc != CURLE_UNSUPPORTED_PROTOCOL && rc != CURLE_TOO_MANY_REDIRECTS;
        } else if (status == 404 || status == 410) {
            throw HttpNotFound(url + ": not found (HTTP " + std::to_string(status) + ")");
        } else if (status >= 500) {
            cause = "server error (HTTP " + std::to_string(status) + ")";
            retryable = true;
        } else if (status < 200 || status >= 300) {
            cause = "HTTP " + std::to_string(status);
        } else {
            return std::move(sink.body);
        }
        if (!retryable || attempt >= options.retries) {
            const std::string message =
                url + ": " + cause + (attempt > 0 ? " (after " + std::to_string(attempt + 1) + " attempts)" : "");
            if (retryable) throw TransientIoError(message);
            throw IoError(message);
        }
        std::this_thread::sleep_for(std::chrono::duration<double>(backoff));
        backoff *= 2;
    }
}

}  // namespace softcam
