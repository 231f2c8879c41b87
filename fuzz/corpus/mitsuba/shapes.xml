<scene version="3.0.0"><default name="s" value="2"/>
<bsdf type="twosided" id="w"><bsdf type="diffuse"><float name="reflectance" value="0.5"/></bsdf></bsdf>
<shape type="cube"><transform name="to_world"><scale value="$s"/><rotate y="1" angle="30"/><translate value="0 1 0"/></transform><ref id="w"/></shape>
<shape type="obj"><string name="filename" value="lamp.obj"/><emitter type="area"><spectrum name="radiance" value="4"/></emitter></shape>
<shape type="rectangle"><boolean name="flip_normals" value="true"/><transform name="to_world"><matrix value="1 0 0 0 0 0 1 2 0 -1 0 0 0 0 0 1"/></transform><emitter type="area"><rgb name="radiance" value="1 2 3"/></emitter></shape>
<sensor type="perspective"><float name="fov" value="45"/><string name="fov_axis" value="smaller"/><transform name="to_world"><lookat origin="0 2 6" target="0 1 0" up="0 1 0"/></transform><film type="hdrfilm"><integer name="width" value="32"/><integer name="height" value="24"/></film></sensor>
<emitter type="constant"/>
</scene>
