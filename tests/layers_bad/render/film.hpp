#pragma once
#include "core/math.hpp"
