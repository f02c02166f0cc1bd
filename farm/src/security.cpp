#include "tessera/farm/security.h"

#include <grpcpp/support/client_interceptor.h>

#include <cstdlib>
#include <fstream>

#include "tessera/error.h"
#include "tessera/file.h"

namespace tessera::farm {

namespace {

std::string trim(const std::string& s) {
    size_t b = s.find_first_not_of(" \t\r\n"), e = s.find_last_not_of(" \t\r\n");
    return b == std::string::npos ? std::string() : s.substr(b, e - b + 1);
}

// Adds the bearer token to the initial metadata of every call on the channel, so that no
// call site can forget it (call credentials would refuse to travel over plaintext channels,
// which loopback farms use).
class TokenInterceptor : public grpc::experimental::Interceptor {
public:
    explicit TokenInterceptor(const std::string* header) : header_(header) {}
    void Intercept(grpc::experimental::InterceptorBatchMethods* m) override {
        if (m->QueryInterceptionHookPoint(
                grpc::experimental::InterceptionHookPoints::PRE_SEND_INITIAL_METADATA))
            m->GetSendInitialMetadata()->emplace("authorization", *header_);
        m->Proceed();
    }

private:
    const std::string* header_;
};

class TokenInterceptorFactory : public grpc::experimental::ClientInterceptorFactoryInterface {
public:
    explicit TokenInterceptorFactory(const std::string& token) : header_("Bearer " + token) {}
    grpc::experimental::Interceptor* CreateClientInterceptor(
        grpc::experimental::ClientRpcInfo*) override {
        return new TokenInterceptor(&header_);
    }

private:
    std::string header_;
};

}  // namespace

std::string readPemFile(const std::string& path, const char* what) {
    std::optional<std::string> pem = readWholeFile(path);
    if (!pem) throwError("cannot read the {} file '{}'", what, path);
    if (pem->empty()) throwError("the {} file '{}' is empty", what, path);
    return std::move(*pem);
}

std::string readTokenFile(const std::string& path) {
    std::ifstream in(path);
    if (!in) throwError("cannot read the token file '{}'", path);
    std::string line;
    while (std::getline(in, line)) {
        line = trim(line);
        if (!line.empty() && line[0] != '#') return line;
    }
    throwError("the token file '{}' holds no token", path);
}

void resolveToken(ChannelSecurity& sec, const std::string& tokenFile, const std::string& envVar) {
    if (!tokenFile.empty()) {
        sec.token = readTokenFile(tokenFile);
        return;
    }
    if (const char* v = std::getenv(envVar.c_str()); v && *v) {
        sec.token = trim(v);
        return;
    }
    if (const char* f = std::getenv((envVar + "_FILE").c_str()); f && *f)
        sec.token = readTokenFile(f);
}

std::shared_ptr<grpc::Channel> makeChannel(const std::string& address, const ChannelSecurity& sec,
                                           grpc::ChannelArguments args) {
    std::shared_ptr<grpc::ChannelCredentials> creds;
    if (sec.usesTls()) {
        grpc::SslCredentialsOptions o;
        if (!sec.tlsCaFile.empty()) o.pem_root_certs = readPemFile(sec.tlsCaFile, "TLS CA");
        if (!sec.tlsCertFile.empty() || !sec.tlsKeyFile.empty()) {
            if (sec.tlsCertFile.empty() || sec.tlsKeyFile.empty())
                throwError("mutual TLS needs both --tls-cert and --tls-key");
            o.pem_cert_chain = readPemFile(sec.tlsCertFile, "TLS certificate");
            o.pem_private_key = readPemFile(sec.tlsKeyFile, "TLS key");
        }
        creds = grpc::SslCredentials(o);
        if (!sec.tlsServerName.empty()) args.SetSslTargetNameOverride(sec.tlsServerName);
    } else {
        creds = grpc::InsecureChannelCredentials();
    }
    std::vector<std::unique_ptr<grpc::experimental::ClientInterceptorFactoryInterface>> ic;
    if (!sec.token.empty()) ic.push_back(std::make_unique<TokenInterceptorFactory>(sec.token));
    return grpc::experimental::CreateCustomChannelWithInterceptors(address, creds, args,
                                                                   std::move(ic));
}

}  // namespace tessera::farm
