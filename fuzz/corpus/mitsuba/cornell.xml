<!-- The Cornell box of cornell.toml as a Mitsuba 3 scene (McGuire's OBJ of the Cornell data,
     CC BY 3.0; see COPYRIGHT-cornell-box.txt): white diffuse surfaces, the ceiling light as an
     area emitter on a rectangle, the direct integrator with emitter samples only. linespace reads
     it as it is (`linespace render scenes/cornell/cornell.xml ...`, warning about the elements it
     skips); Mitsuba estimates the same radiance as linespace's EXR, except on the emitter itself
     (Mitsuba shows its radiance, linespace shades it as a surface) and at edges (pixel filter). -->
<scene version="3.0.0">
    <default name="spp" value="256"/>
    <integrator type="direct"><integer name="emitter_samples" value="$spp"/><integer name="bsdf_samples" value="0"/></integrator>
    <sensor type="perspective">
        <float name="fov" value="40"/>
        <string name="fov_axis" value="y"/>
        <transform name="to_world"><lookat origin="0, 1.25, 3.9" target="0, 0.9, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="512"/><integer name="height" value="512"/></film>
    </sensor>
    <bsdf type="diffuse" id="white"><rgb name="reflectance" value="1, 1, 1"/></bsdf>
    <shape type="obj"><string name="filename" value="cornell-box.obj"/><ref id="white"/></shape>
    <shape type="obj"><string name="filename" value="blockers.obj"/><ref id="white"/></shape>
    <shape type="rectangle">
        <transform name="to_world">
            <scale x="0.235" y="0.19"/><rotate x="1" angle="90"/><translate x="-0.005" y="1.98" z="-0.03"/>
        </transform>
        <emitter type="area"><rgb name="radiance" value="10, 10, 10"/></emitter>
    </shape>
</scene>
