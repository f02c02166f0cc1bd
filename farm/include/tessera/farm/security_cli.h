// The command-line face of ChannelSecurity, shared by `tessera` and `tessera-worker` so both
// spell the options (and their environment variables) the same way.
#pragma once

#include <CLI/CLI.hpp>

#include "tessera/farm/security.h"

namespace tessera::farm {

struct SecurityFlags {
    ChannelSecurity sec;
    std::string tokenFile;
    std::string tokenEnv;  // e.g. TESSERA_CLIENT_TOKEN: the token itself; _FILE: a file
    // Call once the command line is parsed; throws tessera::Error for an unreadable file.
    const ChannelSecurity& resolve() {
        resolveToken(sec, tokenFile, tokenEnv);
        return sec;
    }
};

inline void addSecurityOptions(CLI::App* app, SecurityFlags& f, const std::string& tokenEnv) {
    f.tokenEnv = tokenEnv;
    app->add_option(
        "--token-file", f.tokenFile,
        "File holding the token to present (else $" + tokenEnv + " or $" + tokenEnv + "_FILE)");
    app->add_option("--tls-ca", f.sec.tlsCaFile,
                    "PEM CA that signed the coordinator's certificate: connect with TLS")
        ->envname("TESSERA_TLS_CA");
    app->add_flag("--tls", f.sec.tls, "Connect with TLS, trusting the system's CAs")
        ->envname("TESSERA_TLS");
    app->add_option("--tls-cert", f.sec.tlsCertFile, "PEM client certificate (mutual TLS)")
        ->envname("TESSERA_TLS_CERT");
    app->add_option("--tls-key", f.sec.tlsKeyFile, "PEM key of --tls-cert")
        ->envname("TESSERA_TLS_KEY");
    app->add_option("--tls-server-name", f.sec.tlsServerName,
                    "Name to expect in the coordinator's certificate (default: the host)")
        ->envname("TESSERA_TLS_SERVER_NAME");
}

}  // namespace tessera::farm
