// How a farm program proves who it is and protects the wire: a bearer token sent with every
// call (role-specific: a client token, a worker token) and optional TLS, one or mutual.
// The server side (token check, server credentials) is in the coordinator; this header is the
// part clients and workers share.
#pragma once

#include <grpcpp/grpcpp.h>

#include <memory>
#include <string>

namespace tessera::farm {

struct ChannelSecurity {
    std::string token;        // sent as "authorization: Bearer <token>"; empty: none
    std::string tlsCaFile;    // PEM roots that sign the coordinator's certificate
    bool tls = false;         // TLS with the system roots when no CA file is given
    std::string tlsCertFile;  // our certificate and key, for mutual TLS
    std::string tlsKeyFile;
    std::string tlsServerName;  // overrides the name checked in the coordinator's certificate
    bool usesTls() const { return tls || !tlsCaFile.empty(); }
};

// Reads a token from a file: the first line that is neither empty nor a comment, trimmed.
// Throws tessera::Error with the file name when it cannot.
std::string readTokenFile(const std::string& path);

// Fills `token` from, in order: `tokenFile` when set, else the environment variable `envVar`
// (the token itself), else `envVar`_FILE (a file). Leaves it empty when none is set.
void resolveToken(ChannelSecurity& sec, const std::string& tokenFile, const std::string& envVar);

// Reads a whole PEM (or any) file; throws tessera::Error naming the file.
std::string readPemFile(const std::string& path, const char* what);

// A channel to `address` that attaches the token to every call and speaks TLS when asked.
std::shared_ptr<grpc::Channel> makeChannel(const std::string& address, const ChannelSecurity& sec,
                                           grpc::ChannelArguments args);

}  // namespace tessera::farm
