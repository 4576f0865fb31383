#pragma once
// A scene file that includes a higher layer: check_layers must refuse this tree.
#include "render/film.hpp"
