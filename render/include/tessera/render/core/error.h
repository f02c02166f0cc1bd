#pragma once
#include "tessera/error.h"
